# Copyright 2026 Neck project maintainers. Licensed under the Apache License 2.0.
"""Launch the real-time graph (config/realtime_graph.yaml) on a full ROS 2 install."""

import os

from ament_index_python.packages import get_package_share_directory


def generate_launch_description():
    """Start the simulator and the allocator, placed, as neck-run starts the graph."""
    from neck_bringup.launch_graph import launch_description
    share = get_package_share_directory('neck_bringup')
    return launch_description(os.path.join(share, 'config', 'realtime_graph.yaml'))
