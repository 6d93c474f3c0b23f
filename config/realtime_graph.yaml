# The simulator at real time and the allocator, for topic-based experiments: publish loads on
# /neck/desired_head_load, read /neck/muscle_activations, /neck/head_wrench and
# /neck/joint_states. Run: ros2_ws/neck-run graph config/realtime_graph.yaml (Ctrl-C stops).
# The simulator's physics gets a CPU of its own (cpus: last) and the allocator the others
# (cpus: rest; give a client of yours the same, e.g. taskset -c 0 on two cores): on two cores
# a simulator free to use both preempts the allocator and its answers wait for a core now and
# then (benchmarks/graph_latency.py, placements shared and partitioned side by side).
nodes:
  - name: neck_simulator
    package: neck_sim
    executable: simulator
    cpus: last
  - name: neck_muscle_allocator
    package: neck_muscle_allocator
    executable: allocator
    cpus: rest
    respawn: true
