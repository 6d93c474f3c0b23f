"""
A talker and a listener that exchange neck_msgs/MuscleActivations (transport check).

The talker publishes `segment_count` activations at `rate`; the listener receives them with
the same validation code path (neck_sim.checks.activation_vector) that the simulation node
uses, logs every refused message with its reason, and reports counts when it stops.
"""

import math

from neck_msgs.msg import MuscleActivations
from neck_sim import interface
from neck_sim.checks import activation_vector, InputError
from neck_sim.node_support import spin_until_shutdown
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

TOPIC = interface.MUSCLE_ACTIVATIONS
RELIABLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                      reliability=ReliabilityPolicy.RELIABLE)


def demo_segment_names(count):
    """Return `count` placeholder segment names for the transport demo."""
    return [f'segment_{i:03d}' for i in range(count)]


class DemoTalker(Node):
    """Publish a slowly varying activation pattern; optionally a number of messages only."""

    def __init__(self):
        """Declare parameters and start the publishing timer."""
        super().__init__('demo_talker', namespace=interface.DEFAULT_NAMESPACE)
        self.declare_parameter('rate', 20.0, ParameterDescriptor(
            description='[Hz] publishing rate', read_only=True))
        self.declare_parameter('segment_count', 258, ParameterDescriptor(
            description='number of segments per message', read_only=True))
        self.declare_parameter('message_count', 0, ParameterDescriptor(
            description='stop publishing after this many messages (0: never)',
            read_only=True))
        self.declare_parameter('bad_every', 0, ParameterDescriptor(
            description='make every n-th message invalid (NaN, then length mismatch); 0: off',
            read_only=True))
        self.names = demo_segment_names(self.get_parameter('segment_count').value)
        self.limit = self.get_parameter('message_count').value
        self.bad_every = self.get_parameter('bad_every').value
        self.sent = 0
        self.publisher = self.create_publisher(MuscleActivations, TOPIC, RELIABLE)
        self.timer = self.create_timer(1.0 / self.get_parameter('rate').value, self._tick)

    def _tick(self):
        if self.limit and self.sent >= self.limit:
            self.timer.cancel()
            self.get_logger().info(f'published {self.sent} messages, done')
            return
        msg = MuscleActivations()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = 'head_cog'
        msg.name = self.names
        phase = 0.1 * self.sent
        msg.activation = [0.5 + 0.4 * math.sin(phase + 0.01 * i) for i in range(len(self.names))]
        msg.force = [0.0] * len(self.names)
        self.sent += 1
        if self.bad_every and self.sent % self.bad_every == 0:
            if (self.sent // self.bad_every) % 2:
                msg.activation[3] = float('nan')
            else:
                msg.force = msg.force[:-1]
        self.publisher.publish(msg)


class DemoListener(Node):
    """Receive activations, validate them, count accepted and refused messages."""

    def __init__(self):
        """Declare parameters and subscribe."""
        super().__init__('demo_listener', namespace=interface.DEFAULT_NAMESPACE)
        self.declare_parameter('segment_count', 258, ParameterDescriptor(
            description='number of segments the model has', read_only=True))
        self.names = demo_segment_names(self.get_parameter('segment_count').value)
        self.accepted = 0
        self.refused = 0
        self.subscription = self.create_subscription(
            MuscleActivations, TOPIC, self._on_activations, RELIABLE)

    def _on_activations(self, msg):
        try:
            activation_vector(msg.name, msg.activation, self.names, forces=msg.force)
        except InputError as error:
            self.refused += 1
            self.get_logger().warning(f'refused MuscleActivations: {error}')
            return
        self.accepted += 1
        if self.accepted == 1 or self.accepted % 50 == 0:
            self.get_logger().info(f'accepted {self.accepted} messages '
                                   f'({len(msg.name)} segments each)')


def _report(node):
    if isinstance(node, DemoListener):
        print(f'demo_listener: accepted {node.accepted} refused {node.refused}', flush=True)
    else:
        print(f'demo_talker: sent {node.sent}', flush=True)


def talker_main(args=None):
    """Run the talker until SIGINT/SIGTERM."""
    return spin_until_shutdown(DemoTalker, args, on_exit=_report)


def listener_main(args=None):
    """Run the listener until SIGINT/SIGTERM."""
    return spin_until_shutdown(DemoListener, args, on_exit=_report)
