"""
What every node of the project shares at the ROS boundary (the one rclpy module here).

The Jazzy main() idiom, and the message conversions: wrenches as [fx, fy, fz, mx, my, mz]
(N, N m) and simulated time as builtin_interfaces/Time.
"""

import os
import signal
import sys
import threading
import time
import traceback

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Wrench
from neck_msgs.msg import MuscleActivations
from neck_sim import interface
import numpy as np
import rclpy
from rclpy.duration import Duration
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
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
# The executor of the nodes spun here (spin_until_shutdown, SideSpinner) and of the test
# probe: 'events' (rclpy's EventsExecutor, in C++) or 'single' (rclpy's
# SingleThreadedExecutor, in Python); environment variable NECK_EXECUTOR, 'events' when
# unset. The recorder keeps the single-threaded one: its callbacks take the message info,
# which the Jazzy wheel's EventsExecutor cannot pass (SequenceGaps).
EXECUTORS = ('events', 'single')


def make_executor(context=None):
    """
    Return the executor the project's nodes spin with (NECK_EXECUTOR, see EXECUTORS).

    rclpy's SingleThreadedExecutor rebuilds its wait set in Python for every callback: at
    400 messages/s an echo node spent 0.41 ms of CPU a message with it and 0.20 ms with the
    EventsExecutor, its client 0.61 against 0.22 ms (benchmarks/executor_overhead.py). On
    two cores, the simulator on one, the allocator and a 1000 loads/s client share the
    other: that difference is the margin that keeps most bursts' answers within 1-2 ms.
    """
    kind = os.environ.get('NECK_EXECUTOR', 'events') or 'events'
    if kind not in EXECUTORS:
        raise ValueError(f'NECK_EXECUTOR must be one of {", ".join(EXECUTORS)}, got {kind!r}')
    if kind == 'events':
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:  # an rclpy older than the EventsExecutor's Jazzy backport
            print('[WARN] rclpy has no EventsExecutor: using its SingleThreadedExecutor',
                  file=sys.stderr, flush=True)
        else:
            return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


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
EXIT_STARTUP_ERROR = 1  # the node's STARTUP_ERRORS (spin_until_shutdown)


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


DRAIN_LIMIT = 100  # messages one subscription callback takes from its queue at most


def drain_subscription(subscription, handle, limit=DRAIN_LIMIT):
    """
    Pass the messages already waiting in `subscription`'s queue to handle(msg, info).

    Called from the subscription's own callback: rclpy's executor wraps every message in a
    task and rebuilds its wait set for it (about 0.2 ms a message), so a burst of messages
    is taken here in one go instead, in order, at most `limit` (then the executor's turn
    again: timers and services are not starved). Returns how many were taken.
    """
    taken = 0
    while taken < limit:
        try:
            with subscription.handle:
                message_info = subscription.handle.take_message(subscription.msg_type,
                                                                subscription.raw)
        except InvalidHandle:  # destroyed while draining (shutdown)
            break
        if message_info is None:
            break
        handle(*message_info)
        taken += 1
    return taken


class SequenceGaps:
    """
    Messages a subscription never received: gaps in the publication sequence numbers.

    A reliable publisher with a KEEP_LAST history overwrites samples its readers have not
    acknowledged yet when it publishes faster than they take them; those never arrive, and
    nothing else says so. rclpy gives each message's publication sequence number but not its
    publisher, so gaps are attributed only while exactly one publisher is matched; a new
    publisher (its numbers restart) resets the reference. A message received without its
    number (rclpy's EventsExecutor in the Jazzy wheels cannot pass a callback its message
    info) still counts as received: the next numbered one settles the gap, so a loss is
    counted once a numbered message follows it (under load every message after the first of
    a callback is taken with its number, drain_subscription).
    """

    def __init__(self):
        """Start with nothing missed."""
        self.missed = 0
        self._last = None
        self._unnumbered = 0  # received since the last numbered message, number unknown

    def observe_unnumbered(self):
        """Take one received message whose sequence number is unknown."""
        if self._last is not None:
            self._unnumbered += 1

    def observe(self, sequence, publishers):
        """
        Take one received message's sequence number; return how many before it were missed.

        sequence: info['publication_sequence_number'] (None if unknown); publishers: how
        many publishers the subscription matches now.
        """
        if sequence is None or publishers != 1:
            self._last, self._unnumbered = None, 0
            return 0
        missed = 0
        if self._last is not None and sequence > self._last + 1:
            missed = max(0, sequence - self._last - 1 - self._unnumbered)
            self.missed += missed
        self._last, self._unnumbered = sequence, 0
        return missed


class SideSpinner:
    """
    A node of the process spun by an executor of its own (make_executor) in its own thread.

    rclpy's MultiThreadedExecutor costs about 0.5 ms a callback (a relay node passing a
    258-entry message managed 1684 callbacks/s with it, 3827/s with the single-threaded one),
    so a node whose slow requests must not block its fast ones (the allocator's MVC service
    beside its loads) gives the slow ones to a side node in a thread of their own instead.
    """

    def __init__(self, node, stop):
        """Start spinning `node` until `stop` (the flag list of init_with_stop_flag) is set."""
        self.node = node
        self._stop = stop
        self._executor = make_executor(context=node.context)
        self._executor.add_node(node)
        self._thread = threading.Thread(target=self._spin, daemon=True,
                                        name=f'spin {node.get_name()}')
        self._thread.start()

    def _spin(self):
        try:
            while not self._stop and self.node.context.ok():
                self._executor.spin_once(timeout_sec=0.05)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass

    def join(self, timeout):
        """Wait at most `timeout` [s] for the callback still running; return True if done."""
        self._thread.join(timeout)
        return not self._thread.is_alive()


def exit_code_of(error):
    """Return the exit code a process ending with `error` (None: normally) should have."""
    if error is None:
        return 0
    if isinstance(error, SystemExit):
        return error.code if isinstance(error.code, int) else (0 if error.code is None else 1)
    return 1


def end_without_teardown(code):
    """
    Flush the output and end the process with `code` at once, skipping rclpy's teardown.

    Called when a node's work is done (publishers acknowledged, bag closed, reports printed).
    Two CI runs saw a process hang in destroy_node/rclpy shutdown after that, ignoring
    SIGINT and SIGTERM (which only set the stop flag) until the runner killed it, so the run
    counted as failed. A watchdog thread could not end it: the hang holds the GIL. The
    process's DDS participant goes with the process.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def spin_until_shutdown(node_factory, args=None, on_exit=None, name=None):
    """
    Create the node, spin until SIGINT/SIGTERM, flush its publishers, then shut down.

    The signals only set a flag, so that after spinning the context is still valid and every
    reliable publisher can wait until its subscribers (the bag recorder) have acknowledged
    all it sent: a message published just before the stop is not lost with the process.
    node_factory: callable returning a Node; its attribute `side_nodes` (optional) lists
    further nodes of the process, each spun in a thread of its own (SideSpinner), so that
    their callbacks run beside the main node's; on a stop the side nodes' callbacks still
    running get at most STOP_WAIT_S. on_exit: optional callable(node) run after spinning (for
    final reports). name: the node's default name; given, a node of that (remapped) name
    already running makes this one refuse to start: EXIT_DUPLICATE (2), nothing created or
    published. The node class's STARTUP_ERRORS (optional, a tuple of exception types) raised
    while it is built, and an unknown NECK_EXECUTOR, are reported as one `[FATAL]` line:
    EXIT_STARTUP_ERROR (1). Returns 0
    so console scripts exit cleanly.
    """
    stop = init_with_stop_flag(args)
    node = None
    side = []
    try:
        if name is not None:
            try:
                refuse_duplicate_name(name, args=args)
            except DuplicateNodeError as error:
                print(f'[FATAL] {error}', file=sys.stderr, flush=True)
                return EXIT_DUPLICATE
        try:
            executor = make_executor()
        except ValueError as error:  # NECK_EXECUTOR names no executor: before any node exists
            print(f'[FATAL] {error}', file=sys.stderr, flush=True)
            return EXIT_STARTUP_ERROR
        try:
            node = node_factory()
        except getattr(node_factory, 'STARTUP_ERRORS', ()) as error:
            # A bad configuration (a missing or corrupt model file, a parameter out of its
            # set): one line naming it, not a traceback; nothing was published.
            print(f'[FATAL] {error}', file=sys.stderr, flush=True)
            return EXIT_STARTUP_ERROR
        executor.add_node(node)
        side = [SideSpinner(other, stop) for other in getattr(node, 'side_nodes', ())]
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
        deadline = time.monotonic() + STOP_WAIT_S
        for spinner in side:
            spinner.join(max(0.0, deadline - time.monotonic()))
        if hasattr(node, 'publish_counts'):
            node.publish_counts()  # the final bookkeeping, before the acknowledgement wait
        wait_for_acknowledgements(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # The process ends below without Python's teardown, which would have printed this.
        traceback.print_exc()
        raise
    finally:
        if node is not None:
            if on_exit is not None:
                on_exit(node)
            end_without_teardown(exit_code_of(sys.exc_info()[1]))
        rclpy.try_shutdown()
    return 0
