# Copyright 2026 Neck project maintainers. Licensed under the Apache License 2.0.
"""Launch the validation graph on a full ROS 2 install (`ros2 launch neck_bringup ...`)."""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    """Return the simulator, allocator, validator (recording to `bag`) and experiment."""
    share = get_package_share_directory('neck_bringup')
    params = os.path.join(share, 'config', 'validation.yaml')
    protocol = os.path.join(share, 'config', 'protocols', 'paper.yaml')
    return LaunchDescription([
        SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST'),
        DeclareLaunchArgument('protocol', default_value=protocol,
                              description='protocol YAML (config/protocols/)'),
        DeclareLaunchArgument('bag', default_value='bags/validation',
                              description='bag folder to create'),
        Node(package='neck_sim', executable='simulator', name='neck_simulator',
             parameters=[params]),
        Node(package='neck_muscle_allocator', executable='allocator',
             name='neck_muscle_allocator', parameters=[params], respawn=True),
        Node(package='neck_bringup', executable='validator', name='validator',
             parameters=[params, {'output': LaunchConfiguration('bag')}]),
        Node(package='neck_bringup', executable='experiment', name='experiment',
             parameters=[params, {'protocol_file': LaunchConfiguration('protocol')}]),
    ])
