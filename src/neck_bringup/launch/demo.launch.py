# Copyright 2026 Neck project maintainers. Licensed under the Apache License 2.0.
"""Launch the transport demo (config/demo_graph.yaml) on a full ROS 2 install."""

import os

from ament_index_python.packages import get_package_share_directory


def generate_launch_description():
    """Talker and listener, as `neck-run graph config/demo_graph.yaml` starts them."""
    from neck_bringup.launch_graph import launch_description
    share = get_package_share_directory('neck_bringup')
    return launch_description(os.path.join(share, 'config', 'demo_graph.yaml'))
