# Transport demo graph: a talker and a listener exchanging neck_msgs/MuscleActivations.
# Run: ros2_ws/neck-run graph config/demo_graph.yaml
nodes:
  - name: talker
    package: neck_bringup
    executable: demo_talker
    parameters: [demo.yaml]
  - name: listener
    package: neck_bringup
    executable: demo_listener
    parameters: [demo.yaml]
