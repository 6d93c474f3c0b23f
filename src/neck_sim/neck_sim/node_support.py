"""The Jazzy main() idiom shared by every node of the project (the one rclpy module here)."""

import signal

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

ACK_TIMEOUT_S = 10.0


def spin_until_shutdown(node_factory, args=None, on_exit=None):
    """
    Create the node, spin until SIGINT/SIGTERM, flush its publishers, then shut down.

    The signals only set a flag, so that after spinning the context is still valid and every
    reliable publisher can wait until its subscribers (the bag recorder) have acknowledged
    all it sent: a message published just before the stop is not lost with the process.
    node_factory: callable returning a Node; on_exit: optional callable(node) run after
    spinning (for final reports). Returns 0 so console scripts exit cleanly.
    """
    stop = []
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    node = None
    try:
        node = node_factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
        for publisher in node.publishers:
            publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
