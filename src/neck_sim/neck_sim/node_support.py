"""The Jazzy main() idiom shared by every node of the project (the one rclpy module here)."""

import rclpy
from rclpy.executors import ExternalShutdownException


def spin_until_shutdown(node_factory, args=None, on_exit=None):
    """
    Create the node, spin until SIGINT/SIGTERM, then destroy it and shut rclpy down.

    node_factory: callable returning a Node; on_exit: optional callable(node) run after
    spinning (for final reports). Returns 0 so console scripts exit cleanly.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = node_factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
