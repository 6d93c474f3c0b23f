"""
Simulated human neck: model data, MJCF builder, Hill muscles and MuJoCo physics core.

Everything in this package except the *_node modules is plain Python (numpy, mujoco) without
rclpy, so that it can be used and tested without ROS.
"""
