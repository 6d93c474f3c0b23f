# Bag recorder (neck_bringup recorder). `output` is set per run by the main job.
/**/recorder:
  ros__parameters:
    output: ''                # empty: bags/recorder_<date>_<time>
    storage: sqlite3          # sqlite3 or mcap
    topics:                   # "name:pkg/msg/Type"; an empty list records every topic seen
      - muscle_activations:neck_msgs/msg/MuscleActivations   # relative: /neck/...
