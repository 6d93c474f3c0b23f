# Copyright 2026 Neck project maintainers. Licensed under the Apache License 2.0.
"""
Launch the validation graph on a full ROS 2 install (`ros2 launch neck_bringup ...`).

The nodes come from config/validation_graph.yaml, the file the runner and the main job use
(neck_bringup.launch_graph): the launch shuts down when the experiment exits.
Arguments: protocol:=FILE, bag:=FOLDER.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration


def _graph(context):
    from neck_bringup.launch_graph import launch_description
    share = get_package_share_directory('neck_bringup')
    overrides = {
        'experiment': {'protocol_file': LaunchConfiguration('protocol').perform(context)},
        'validator': {'output': LaunchConfiguration('bag').perform(context)},  # '' = default
    }
    graph = os.path.join(share, 'config', 'validation_graph.yaml')
    return launch_description(graph, overrides).entities


def generate_launch_description():
    """Return the graph of config/validation_graph.yaml with its launch arguments."""
    share = get_package_share_directory('neck_bringup')
    protocol = os.path.join(share, 'config', 'protocols', 'paper.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('protocol', default_value=protocol,
                              description='protocol YAML (config/protocols/)'),
        DeclareLaunchArgument('bag', default_value='',
                              description='bag folder to create (empty: '
                                          'bags/validator_<date>_<time>)'),
        OpaqueFunction(function=_graph),
    ])
