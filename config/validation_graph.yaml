# The validation graph: simulator (isometric), allocator, validator (records the bag) and
# the experiment runner, which ends the run when its protocol is done. The simulator's physics
# has a CPU of its own (cpus: last) and the rest of the graph the others (cpus: rest): on two
# cores that keeps the allocator's answers from waiting for a core (neck_bringup.runner).
nodes:
  - name: neck_simulator
    package: neck_sim
    executable: simulator
    parameters: [validation.yaml]
    cpus: last
  - name: neck_muscle_allocator
    package: neck_muscle_allocator
    executable: allocator
    parameters: [validation.yaml]
    cpus: rest
    respawn: true
  - name: validator
    package: neck_bringup
    executable: validator
    parameters: [validation.yaml]
    cpus: rest
  - name: experiment
    package: neck_bringup
    executable: experiment
    parameters: [validation.yaml]
    cpus: rest
    exit_shuts_down: true
