# Parameters of the validation graph (config/validation_graph.yaml).
/**/neck_simulator:
  ros__parameters:
    timestep: 0.001          # [s] implicitfast; equal to RK4 at 2e-5 s (benchmarks/sim_speed.py)
    publish_rate: 100.0      # [Hz of simulated time]
    real_time_factor: 0.0    # 0: as fast as possible (validation runs); 1.0 for real time
    mode: isometric          # skull held at the head COG (de Bruijn et al. 2016, sec. 7)
    # Held in five directions, free vertically: a subject's head pushes against a pad, not a
    # weld, so the spine carries the muscles' compression, as the static model assumes.
    # 'rigid' (the paper's weld) puts that compression into the fixture instead (see
    # docs/verification/tradeoff/tradeoff.md).
    fixture: vertical_free
    start_paused: true       # the experiment resumes it once the recorder listens
/**/neck_muscle_allocator:
  ros__parameters:
    use_sim_time: true       # every node but the simulator (which makes /clock) follows it
    variant: full
    tolerance: 0.01          # each equilibrium row within 1 % of |M_des|
    solver: dual_newton
    caps: ['']
/**/validator:
  ros__parameters:
    use_sim_time: true
    output: ''               # the main job sets it; empty: bags/validator_<date>_<time>
    storage: sqlite3
    tolerance: 0.05          # pass threshold on the relative deviation (target < 5 %)
    window: 0.1              # [s] steady-state window
    max_wait: 1.0            # [s] the paper's 1 s settling time
    gap_timeout: 0.5         # [s]
    topics:
      # relative names: resolved in the validator's namespace (/neck unless remapped)
      - /clock:rosgraph_msgs/msg/Clock
      - joint_states:sensor_msgs/msg/JointState
      - head_wrench:geometry_msgs/msg/WrenchStamped
      - desired_head_load:geometry_msgs/msg/WrenchStamped
      - muscle_activations:neck_msgs/msg/MuscleActivations
      - experiment_step:neck_msgs/msg/ExperimentStep
      - steady_state_comparison:neck_msgs/msg/SteadyStateComparison
      - sim_events:std_msgs/msg/String
      - published_counts:neck_msgs/msg/PublishedCounts
/**/experiment:
  ros__parameters:
    use_sim_time: true
    protocol_file: config/protocols/paper.yaml   # set per run by the main job
    simulator: neck_simulator  # relative: /neck/neck_simulator
    recorder: validator
