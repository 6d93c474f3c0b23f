# The validation graph: simulator (isometric), allocator, validator (records the bag) and
# the experiment runner, which ends the run when its protocol is done.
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
