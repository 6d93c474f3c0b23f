"""
What every node of the project shares at the ROS boundary (the one rclpy module here).

The Jazzy main() idiom, and the message conversions: wrenches as [fx, fy, fz, mx, my, mz]
(N, N m) and simulated time as builtin_interfaces/Time.
"""

import signal
import sys
import time

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Wrench
from neck_msgs.msg import MuscleActivations
from neck_sim import interface
import numpy as np
import rclpy
from rclpy.duration import Duration
from rclpy.executors import (ExternalShutdownException, MultiThreadedExecutor,
                             SingleThreadedExecutor)
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

# The QoS of every stream of the graph: reliable with a deep history, so that a burst (the
# experiment's 1000 loads) or a slow reader does not drop samples a recording must hold.
LOSSLESS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                      reliability=ReliabilityPolicy.RELIABLE)
# [s] how long a stopping node waits, in total over its publishers, for subscribers to
# acknowledge what it sent: on loopback a live recorder acknowledges within milliseconds, so
# this only bounds what a dead peer costs.
ACK_TIMEOUT_S = 1.0
# Statuses of allocator answers: applied, ignored (no activations to apply); anything else is
# refused. Shared by the simulator and the validator, which compares only what was applied.
USABLE = (MuscleActivations.STATUS_OK, MuscleActivations.STATUS_INFEASIBLE)
UNUSABLE = (MuscleActivations.STATUS_INVALID_INPUT, MuscleActivations.STATUS_SOLVER_ERROR,
            MuscleActivations.STATUS_SKIPPED)
STOP_WAIT_S = 0.5  # [s] a stop waits at most this long for callbacks still running


COUNTS_PERIOD_S = 1.0  # [s] wall clock between two neck_msgs/PublishedCounts of a node


def publish_counts_periodically(node, counts):
    """
    Publish a node's counts as neck_msgs/PublishedCounts about every COUNTS_PERIOD_S.

    `counts` ({resolved topic: messages sent}) is kept current by `node`; the timer runs on
    the wall clock, also while simulated time stands still. Returns a function that
    publishes once more (call it when stopping).
    """
    from neck_msgs.msg import PublishedCounts
    from rclpy.clock import Clock, ClockType
    publisher = node.create_publisher(PublishedCounts, interface.PUBLISHED_COUNTS, LOSSLESS)

    def publish():
        message = PublishedCounts(node=node.get_fully_qualified_name())
        now = time.time_ns()
        message.stamp.sec, message.stamp.nanosec = now // 10**9, now % 10**9
        message.topics = sorted(counts)
        message.counts = [int(counts[topic]) for topic in message.topics]
        publisher.publish(message)

    node.create_timer(COUNTS_PERIOD_S, publish, clock=Clock(clock_type=ClockType.STEADY_TIME))
    return publish


def wrench_to_vector(wrench):
    """Return [fx, fy, fz, mx, my, mz] of a geometry_msgs/Wrench (or anything shaped so)."""
    f, m = wrench.force, wrench.torque
    return np.array([f.x, f.y, f.z, m.x, m.y, m.z], dtype=float)


def vector_to_wrench(vector):
    """Return a geometry_msgs/Wrench from a 6-vector [N, N m]."""
    wrench = Wrench()
    (wrench.force.x, wrench.force.y, wrench.force.z,
     wrench.torque.x, wrench.torque.y, wrench.torque.z) = (float(v) for v in vector)
    return wrench


def to_time(seconds):
    """Return a builtin_interfaces/Time for `seconds` of simulated time."""
    # Round once in integer nanoseconds, so that 1.9999999999 s becomes 2 s, not 1 s + 0 ns.
    total = int(round(seconds * 1e9))
    return Time(sec=total // 1_000_000_000, nanosec=total % 1_000_000_000)


def stamp_seconds(stamp):
    """Return a builtin_interfaces/Time as float seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


def init_with_stop_flag(args=None):
    """
    Initialize rclpy with SIGINT/SIGTERM only setting a flag; return the flag (a list).

    The context stays valid after a signal, so a node can still finish its work (flush its
    publishers, drain its subscriptions) before it shuts down.
    """
    stop = []
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    return stop


# [s] how long a starting node looks for another node of its name before it runs: discovery
# announces every 1 s (config/dds/fastdds_loopback.xml); a joining participant found the
# graph within 1.3 s on an idle machine, later on a loaded one (tests), hence 2.5 s.
DUPLICATE_CHECK_S = 2.5
EXIT_DUPLICATE = 2


class DuplicateNodeError(RuntimeError):
    """Another node with this node's fully qualified name runs in the same domain."""


def resolved_node_name(default_name, default_namespace='/', args=None):
    """
    Return (name, namespace) a node will have after the command line's remaps.

    Reads `-r`/`--remap` rules `__node:=NAME` (also `__name`) and `__ns:=/NS` after
    --ros-args in `args` (default sys.argv), as rcl applies them to every node.
    """
    argv = sys.argv if args is None else list(args)
    name, namespace = default_name, default_namespace
    in_ros_args = False
    tokens = iter(argv)
    for token in tokens:
        if token == '--ros-args':
            in_ros_args = True
        elif token == '--':
            in_ros_args = False
        elif in_ros_args and token in ('-r', '--remap'):
            target, _, value = next(tokens, '').rpartition(':=')
            node_prefix, _, key = target.rpartition(':')
            if node_prefix and node_prefix != default_name:
                continue  # a rule for another node
            if key in ('__node', '__name'):
                name = value
            elif key == '__ns':
                namespace = value if value.startswith('/') else '/' + value
    return name, namespace


def refuse_duplicate_name(default_name, args=None, window_s=DUPLICATE_CHECK_S,
                          default_namespace='/' + interface.DEFAULT_NAMESPACE):
    """
    Raise DuplicateNodeError if a node of the (remapped) name already runs; call after init.

    Looks for `window_s` [s] through a hidden probe node that ignores the global remaps,
    before the node itself exists: the node becomes visible only after its check passed, so
    a running node is never stopped by a newcomer, only the newcomer refuses.
    """
    import os

    import rclpy
    name, namespace = resolved_node_name(default_name, default_namespace, args=args)
    full_name = namespace.rstrip('/') + '/' + name
    probe = rclpy.create_node(f'_startup_check_{os.getpid()}', use_global_arguments=False,
                              start_parameter_services=False, enable_rosout=False)
    try:
        deadline = time.monotonic() + window_s
        while time.monotonic() < deadline:
            if (name, namespace) in probe.get_node_names_and_namespaces():
                raise DuplicateNodeError(
                    f'a node named {full_name} is already running in ROS_DOMAIN_ID='
                    f'{os.environ.get("ROS_DOMAIN_ID", "0")}; not starting a second one (name '
                    'this one differently: --ros-args -r __node:=NAME or -r __ns:=/NAMESPACE)')
            time.sleep(0.05)
    finally:
        probe.destroy_node()


def wait_for_acknowledgements(node, timeout_s=ACK_TIMEOUT_S):
    """
    Wait until every reliable subscriber acknowledged what `node` published, <= timeout_s.

    One deadline for all publishers, so a dead peer costs at most `timeout_s` [s] in total.
    Returns the number of publishers whose messages were not all acknowledged in time.
    """
    deadline = time.monotonic() + timeout_s
    unacknowledged = 0
    for publisher in node.publishers:
        remaining = max(0.0, deadline - time.monotonic())
        if not publisher.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9))):
            unacknowledged += 1
    return unacknowledged


def spin_until_shutdown(node_factory, args=None, on_exit=None, threads=1, name=None):
    """
    Create the node, spin until SIGINT/SIGTERM, flush its publishers, then shut down.

    The signals only set a flag, so that after spinning the context is still valid and every
    reliable publisher can wait until its subscribers (the bag recorder) have acknowledged
    all it sent: a message published just before the stop is not lost with the process.
    node_factory: callable returning a Node; on_exit: optional callable(node) run after
    spinning (for final reports); threads: more than 1 spins a MultiThreadedExecutor, so that
    callbacks of different callback groups run side by side (the allocator's MVC service
    beside its loads); on a stop it waits at most STOP_WAIT_S for callbacks still running.
    name: the node's default name; given, a node of that (remapped) name already running
    makes this one refuse to start: EXIT_DUPLICATE (2), nothing created or published.
    Returns 0 so console scripts exit cleanly.
    """
    stop = init_with_stop_flag(args)
    node = None
    try:
        if name is not None:
            try:
                refuse_duplicate_name(name, args=args)
            except DuplicateNodeError as error:
                print(f'[FATAL] {error}', file=sys.stderr, flush=True)
                return EXIT_DUPLICATE
        node = node_factory()
        executor = (MultiThreadedExecutor(num_threads=threads) if threads > 1
                    else SingleThreadedExecutor())
        executor.add_node(node)
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
        if threads > 1:
            executor.shutdown(timeout_sec=STOP_WAIT_S)
        if hasattr(node, 'publish_counts'):
            node.publish_counts()  # the final bookkeeping, before the acknowledgement wait
        wait_for_acknowledgements(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
