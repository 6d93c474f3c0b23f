# The validation graph: simulator (isometric), allocator, validator (records the bag) and
# the experiment runner, which ends the run when its protocol is done. No CPU placement: the
# simulator runs as fast as it can here (a whole core either way), and with the other three
# nodes on the one core left the experiment's round trips were no shorter (max 4.3-8.8 ms
# and once 68 ms, against 4.2-6.2 ms unplaced, make validate, two runs each); the real-time
# graph (realtime_graph.yaml) is where the placement pays.
nodes:
  - name: neck_simulator
    package: neck_sim
    executable: simulator
    parameters: [validation.yaml]
  - name: neck_muscle_allocator
    package: neck_muscle_allocator
    executable: allocator
    parameters: [validation.yaml]
    respawn: true
  - name: validator
    package: neck_bringup
    executable: validator
    parameters: [validation.yaml]
  - name: experiment
    package: neck_bringup
    executable: experiment
    parameters: [validation.yaml]
    exit_shuts_down: true
