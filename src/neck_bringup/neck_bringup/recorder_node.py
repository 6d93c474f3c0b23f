"""
Record topics into a rosbag2 bag (the neck environment's `ros2 bag record`).

Messages are taken from the wire as serialized CDR bytes (raw subscriptions) and written
unchanged, with the publishers' offered QoS in the bag's metadata (taken when a topic's first
message arrives, so its publishers are known). Stamps are the receive time: wall clock by
default, or with `stamp_clock:=node` the node's clock, i.e. simulated time when
`use_sim_time:=true` (as `ros2 bag record --use-sim-time`).

Crash safety: the bag is made durable every `flush_period` (and metadata.yaml kept current),
so a SIGKILL loses at most that much; `python -m neck_bringup.bag_tools repair BAG` makes
such a bag readable. A storage error (disk full) is reported at once as a line
`recorder: error: ...`; what was durable is kept, later messages are counted as lost and the
node exits 1 at the end. SIGINT and SIGTERM do not kill the node at once: it stops taking new
work, drains every message already delivered to it (at most DRAIN_MAX_S), closes the bag and
prints the per-topic counts as one line `recorder: recorded {...}` for tests and reports.
Messages a publisher sent but overwrote in its history before they were delivered (a
KEEP_LAST publisher faster than the recording) are not in the bag; they are found as gaps in
its sequence numbers (while one publisher per topic is matched), warned of at the first and
counted in a line `recorder: missed {...}` at the end.
"""

import collections
import json
import shutil
import sys
import time

from builtin_interfaces.msg import Time
from neck_bringup.bag_tools import BagError, BagWriter, FLUSH_PERIOD_S, offered_qos
from neck_bringup.ros2cli import interface_class
from neck_msgs.msg import RecorderStatus
from neck_sim import interface
from neck_sim.node_support import (DuplicateNodeError, end_without_teardown, exit_code_of,
                                   EXIT_DUPLICATE, init_with_stop_flag, refuse_duplicate_name,
                                   SequenceGaps)
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

DRAIN_IDLE_S = 0.3
STATUS_PERIOD_S = 0.2
IGNORED_TOPICS = ('/rosout', '/parameter_events')
MAX_ERROR_CHARS = 500
# A drain ends at the latest this long after the stop, even if publishers are still sending.
DRAIN_MAX_S = 2.0


def _wall_time():
    """Return the system clock as builtin_interfaces/Time."""
    now = time.time_ns()
    return Time(sec=now // 1_000_000_000, nanosec=now % 1_000_000_000)


def _capped(text):
    return text if len(text) <= MAX_ERROR_CHARS else text[:MAX_ERROR_CHARS] + '...'


def message_class(type_name):
    """Return (class, 'pkg/msg/Type') of 'pkg/msg/Type' or 'pkg/Type'; ValueError if unknown."""
    parts = type_name.split('/')
    full_name = '/'.join([parts[0], 'msg', parts[1]] if len(parts) == 2 else parts)
    return interface_class(type_name), full_name


class Recorder(Node):
    """Subscribe to the configured topics (or all) and write every message to a bag."""

    DEFAULT_NAME = interface.RECORDER

    def __init__(self, node_name=None):
        """Declare parameters, open the bag and subscribe."""
        super().__init__(node_name or self.DEFAULT_NAME, namespace=interface.DEFAULT_NAMESPACE)
        self.declare_parameter('output', '', ParameterDescriptor(
            description='bag folder to create (must not exist); empty: '
                        'bags/<node name>_<date>_<time>, as ros2 bag record names its bags',
            read_only=True))
        self.declare_parameter('storage', 'sqlite3', ParameterDescriptor(
            description='rosbag2 storage: sqlite3 or mcap', read_only=True))
        self.declare_parameter('topics', [''], ParameterDescriptor(
            description='topics to record as "name:pkg/msg/Type"; empty: every topic seen',
            read_only=True))
        self.declare_parameter('discovery_period', 0.5, ParameterDescriptor(
            description='[s] how often to look for new topics when recording all',
            read_only=True, floating_point_range=[FloatingPointRange(
                from_value=0.01, to_value=60.0)]))
        self.declare_parameter('flush_period', FLUSH_PERIOD_S, ParameterDescriptor(
            description='[s] longest time between two flushes to disk (what a crash loses)',
            read_only=True, floating_point_range=[FloatingPointRange(
                from_value=0.01, to_value=1.0)]))
        self.declare_parameter('stamp_clock', 'wall', ParameterDescriptor(
            description='receive stamps from "wall" (system clock) or "node" (the node clock: '
            'simulated time with use_sim_time)', read_only=True))
        stamp_clock = self.get_parameter('stamp_clock').value
        if stamp_clock not in ('wall', 'node'):
            raise ValueError(f'stamp_clock must be "wall" or "node", not {stamp_clock!r}')
        self._now_ns = (time.time_ns if stamp_clock == 'wall'
                        else lambda: self.get_clock().now().nanoseconds)
        output = (self.get_parameter('output').value
                  or f'bags/{self.get_name()}_{time.strftime("%Y%m%d_%H%M%S")}')
        storage = self.get_parameter('storage').value
        flush_period = self.get_parameter('flush_period').value
        self.bag = BagWriter(output, storage=storage, flush_period=flush_period)
        self.get_logger().info(f'recording into {output} ({storage})')
        self.lost = collections.Counter()
        # Messages published but never delivered (gaps in a publisher's sequence numbers):
        # not in the bag, and said so (a warning at the first, the count at the end).
        self.gaps = collections.defaultdict(SequenceGaps)
        self._error_reported = False
        self._types = {}
        self._recorded_topics = {}
        self.create_timer(flush_period, self._flush)
        # Which publishers the recording has matched and what it wrote, so that a run can
        # wait for all of them before anything is published (not recorded itself). A steady
        # clock: with use_sim_time the ROS clock stands still while the simulator is paused,
        # which is exactly when a run waits for this status.
        self.status_pub = self.create_publisher(RecorderStatus, interface.RECORDER_STATUS, 10)
        self.create_timer(STATUS_PERIOD_S, self._publish_status,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        topics = [t for t in self.get_parameter('topics').value if t]
        for entry in topics:
            name, _, type_name = entry.partition(':')
            self._subscribe(name, type_name)
        self._discovery = None
        if not topics:
            self._discovery = self.create_timer(
                self.get_parameter('discovery_period').value, self._discover)
            self._discover()

    def _subscribe(self, topic, type_name, best_effort=False):
        # Relative names (config/validation.yaml) are recorded under their resolved name, so
        # a neck started in another namespace records its own topics.
        topic = self.resolve_topic_name(topic)
        cls, full_name = message_class(type_name)
        if full_name not in self.bag.typestore.fielddefs:
            raise ValueError(f'message type {full_name} unknown to the bag writer')
        self._types[topic] = full_name
        # Reliable + keep-all: a full reader queue throttles the writer instead of dropping
        # samples, so a recording loses nothing that a reliable publisher sent.
        if best_effort:
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                             reliability=ReliabilityPolicy.BEST_EFFORT)
        else:
            qos = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self._recorded_topics[topic] = self.create_subscription(
            cls, topic, lambda data, info, t=topic: self._on_message(t, data, info), qos,
            raw=True)

    def _discover(self):
        for topic, types in self.get_topic_names_and_types():
            if (topic in self._recorded_topics or topic in IGNORED_TOPICS
                    or topic == self.status_pub.topic_name):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            best_effort = any(p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                              for p in publishers)
            try:
                self._subscribe(topic, types[0], best_effort)
                self.get_logger().info(f'recording {topic} [{types[0]}]')
            except (ImportError, AttributeError, ValueError) as error:
                self.get_logger().warning(f'cannot record {topic}: {error}')

    def missed(self):
        """Return {topic: messages published but never delivered} (nonzero ones)."""
        return {topic: gaps.missed for topic, gaps in self.gaps.items() if gaps.missed}

    def _on_message(self, topic, data, info=None):
        stamp = self._now_ns()
        gaps = self.gaps[topic]
        before = gaps.missed
        if info is not None and gaps.observe(info.get('publication_sequence_number'),
                                             self._recorded_topics[topic].get_publisher_count()):
            if before == 0:
                self.get_logger().warning(
                    f'{topic}: messages published but never delivered, not in the bag (gaps '
                    "in the publisher's sequence numbers: its history overwrote them); the "
                    'count is printed at the end')
        try:
            if not self.bag.has_topic(topic):
                self.bag.add_topic(topic, self._types[topic], self._offered_qos(topic))
            self.bag.write_serialized(topic, data, stamp)
        except BagError as error:
            self._report_error(error)
            self.lost[topic] += 1

    def _offered_qos(self, topic):
        """Return the QoS the publishers of `topic` offer (rosbags Qos, one per publisher)."""
        return [offered_qos(q.history, q.depth, q.reliability, q.durability,
                            q.deadline.nanoseconds, q.lifespan.nanoseconds, q.liveliness,
                            q.liveliness_lease_duration.nanoseconds,
                            q.avoid_ros_namespace_conventions)
                for q in (info.qos_profile for info in self.get_publishers_info_by_topic(topic))]

    def _flush(self):
        try:
            self.bag.flush()
        except BagError as error:
            self._report_error(error)

    def _report_error(self, error):
        """Say once, at once, that the bag stopped taking messages."""
        if not self._error_reported:
            self._error_reported = True
            self.get_logger().error(f'{error}; further messages are counted as lost')
            print(f'recorder: error: {error}', flush=True)

    def status(self):
        """Return the neck_msgs/RecorderStatus of the recording now."""
        message = RecorderStatus()
        message.stamp = _wall_time()
        matched = self.matched_publishers()
        message.topics = sorted(matched)
        message.matched_publishers = [matched[t] for t in message.topics]
        message.recorded = [self.bag.counts[t] for t in message.topics]
        message.lost = [self.lost[t] for t in message.topics]
        message.error = _capped(str(self.bag.error)) if self.bag.error is not None else ''
        return message

    def _publish_status(self):
        self.status_pub.publish(self.status())

    def matched_publishers(self):
        """Return {topic: number of publishers matched with the recording subscription}."""
        return {topic: sub.get_publisher_count() for topic, sub in self._recorded_topics.items()}

    def discard_bag(self):
        """Close and delete this node's bag if nothing was written to it (a failed start)."""
        self.bag.close()
        if not sum(self.bag.counts.values()):
            shutil.rmtree(self.bag.path, ignore_errors=True)

    def close(self):
        """Close the bag and return the per-topic counts (raises BagError if it failed)."""
        if self.bag.error is None:
            for topic, type_name in self._types.items():  # topics that stayed silent
                if not self.bag.has_topic(topic):
                    self.bag.add_topic(topic, type_name, self._offered_qos(topic))
        self.bag.close()
        if self.bag.error is not None:
            raise self.bag.error
        return dict(self.bag.counts)


def main(args=None):
    """Run the recorder until SIGINT/SIGTERM, then drain, close the bag and report."""
    run_recording_node(Recorder, args=args)


def run_recording_node(node_class, args=None):
    """
    Run a Recorder (or a subclass) until SIGINT/SIGTERM, then drain, close and report.

    On a signal the node stops taking new work, delivered messages are drained, the bag is
    closed and the counts printed; a subclass's `report()` is called last.
    """
    stop = init_with_stop_flag(args)
    node = None
    try:
        try:
            refuse_duplicate_name(node_class.DEFAULT_NAME, args=args)
        except DuplicateNodeError as error:  # before the node exists: no bag is created
            print(f'recorder: error: {error}', flush=True)
            raise SystemExit(EXIT_DUPLICATE)
        node = node_class()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop:
            executor.spin_once(timeout_sec=0.1)
        if hasattr(node, 'publish_counts'):
            node.publish_counts()  # its own final bookkeeping, drained into the bag below
        # Drain: deliver everything that reached this process before the stop.
        idle_since = drain_start = time.monotonic()
        before = sum(node.bag.counts.values())
        while (time.monotonic() - idle_since < DRAIN_IDLE_S
               and time.monotonic() - drain_start < DRAIN_MAX_S):
            executor.spin_once(timeout_sec=0.02)
            now = sum(node.bag.counts.values())
            if now != before:
                before, idle_since = now, time.monotonic()
        try:
            counts, failure = node.close(), None
        except BagError as error:
            counts, failure = dict(node.bag.durable_counts), error
        print('recorder: recorded ' + json.dumps(counts, sort_keys=True), flush=True)
        if node.lost:
            print('recorder: lost ' + json.dumps(dict(node.lost), sort_keys=True), flush=True)
        if node.missed():
            print('recorder: missed ' + json.dumps(node.missed(), sort_keys=True)
                  + " (published, never delivered: the publishers' histories overwrote them)",
                  flush=True)
        if hasattr(node, 'report'):
            node.report()
        if failure is not None:
            print(f'recorder: error: {failure}', flush=True)
            raise SystemExit(1)
    except SystemExit:
        raise
    except Exception as error:  # report and exit non-zero; the bag is closed if it was open
        print(f'recorder: error: {error}', flush=True)
        if node is not None:
            try:
                node.close()
            except BagError:
                pass  # already reported; the durable part and its metadata stay
        raise SystemExit(1)
    finally:
        if node is not None:
            end_without_teardown(exit_code_of(sys.exc_info()[1]))
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
