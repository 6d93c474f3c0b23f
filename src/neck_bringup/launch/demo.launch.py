# Copyright 2026 Neck project maintainers. Licensed under the Apache License 2.0.
"""Launch the transport demo on a full ROS 2 install (`ros2 launch neck_bringup ...`)."""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import SetEnvironmentVariable
from launch_ros.actions import Node


def generate_launch_description():
    """Talker and listener with the parameters of config/demo.yaml."""
    params = os.path.join(get_package_share_directory('neck_bringup'), 'config', 'demo.yaml')
    return LaunchDescription([
        SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST'),
        Node(package='neck_bringup', executable='demo_talker', name='talker',
             parameters=[params]),
        Node(package='neck_bringup', executable='demo_listener', name='listener',
             parameters=[params]),
    ])
