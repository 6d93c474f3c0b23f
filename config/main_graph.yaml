# The main job's graph until the neck model lands: the 258-segment transport demo plus the
# bag recorder. neck_bringup.main_job sets the recorder's output folder under bags/.
nodes:
  - name: talker
    package: neck_bringup
    executable: demo_talker
    parameters: [demo.yaml]
  - name: listener
    package: neck_bringup
    executable: demo_listener
    parameters: [demo.yaml]
  - name: recorder
    package: neck_bringup
    executable: recorder
    parameters: [recorder.yaml]
