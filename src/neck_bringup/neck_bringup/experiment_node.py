"""
The experiment runner: plays a protocol (neck_bringup.experiment) onto the graph.

1. Waits until the simulator's services, the MVC service and the validator (which records the
   bag) are up, and until the validator reports (/neck/recorder_status) that its recording
   has matched every publisher of the run, so that no message is published unrecorded.
2. Resolves 'direction + fraction' steps with /neck/compute_mvc.
3. Starts the (paused) simulator and plays the steps in simulated time (/clock): each step
   publishes a neck_msgs/ExperimentStep on /neck/experiment_step and its load on
   /neck/desired_head_load.
   In lockstep (the default) the simulator is paused from each load until the allocator's
   answer has arrived (or `answer_timeout` passed), so the dynamic model gets the static
   model's activations at the step's start however long the solve takes; it then runs until
   the step's end exactly (~/run_until) and pauses there itself, so the next step's load
   meets it at that time, not at whatever time a pause request reached a simulator running
   as fast as it can (40-50 ms of simulated time later, before ~/run_until).
4. After the last hold it pauses the simulator, prints its counts and exits, which ends the
   graph when the runner has exit_shuts_down set for it.
"""

import json
import sys
import time

from geometry_msgs.msg import WrenchStamped
from neck_bringup.experiment import clock_jump, load_protocol, ProtocolError
from neck_msgs.msg import ExperimentStep, MuscleActivations, RecorderStatus
from neck_msgs.srv import ComputeMvc, RunUntil
from neck_muscle_allocator.allocator import MVC_DIRECTIONS
from neck_sim import interface
from neck_sim.node_support import (COUNTS_PERIOD_S, DuplicateNodeError, EXIT_DUPLICATE,
                                   LOSSLESS, publish_counts_periodically,
                                   refuse_duplicate_name,
                                   wait_for_acknowledgements)
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

STARTUP_TIMEOUT = 60.0  # [s] wall clock
# Publishers the recorder must have matched before the run starts (a message published
# before the match would never reach the bag): the simulator's three streams, the
# allocator and this node on /neck/muscle_activations, this node's loads and labels.
REQUIRED_PUBLISHERS = {interface.CLOCK: 1, interface.JOINT_STATES: 1, interface.HEAD_WRENCH: 1,
                       interface.MUSCLE_ACTIVATIONS: 2, interface.DESIRED_HEAD_LOAD: 1,
                       interface.EXPERIMENT_STEP: 1}


class ExperimentRunner(Node):
    """Play one protocol; `done` is set when it has finished (or failed)."""

    def __init__(self):
        """Load the protocol and create the clients and publishers."""
        super().__init__(interface.EXPERIMENT, namespace=interface.DEFAULT_NAMESPACE)
        self.declare_parameter('protocol_file', '', ParameterDescriptor(
            description='protocol YAML (neck_bringup.experiment)', read_only=True))
        self.declare_parameter('simulator', interface.SIMULATOR, ParameterDescriptor(
            description='name of the simulator node (its ~/resume and ~/pause), relative to '
                        "this node's namespace",
            read_only=True))
        self.declare_parameter('recorder', 'validator', ParameterDescriptor(
            description='node that records the bag; the run starts when it is up',
            read_only=True))
        self.declare_parameter('lockstep', True, ParameterDescriptor(
            description='pause the simulator from each load until the allocator answered it '
                        '(deterministic runs); off: loads go out in simulated time only'))
        self.declare_parameter('answer_timeout', 3.0, ParameterDescriptor(
            description='[s] wall-clock wait for an answer in lockstep before going on',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=600.0)]))
        self.protocol = load_protocol(self.get_parameter('protocol_file').value)
        simulator = self.get_parameter('simulator').value
        self.resume = self.create_client(Trigger, f'{simulator}/resume')
        self.pause = self.create_client(Trigger, f'{simulator}/pause')
        self.run_until = self.create_client(RunUntil, f'{simulator}/run_until')
        self.mvc = self.create_client(ComputeMvc, interface.COMPUTE_MVC)
        self.load_pub = self.create_publisher(WrenchStamped, interface.DESIRED_HEAD_LOAD,
                                              LOSSLESS)
        self.step_pub = self.create_publisher(ExperimentStep, interface.EXPERIMENT_STEP,
                                              LOSSLESS)
        self.bad_pub = self.create_publisher(MuscleActivations, interface.MUSCLE_ACTIVATIONS,
                                             LOSSLESS)
        # Counts per resolved topic name (as in the bag).
        self.published = {p.topic_name: 0 for p in (self.load_pub, self.step_pub,
                                                    self.bad_pub)}
        self.publish_counts = publish_counts_periodically(self, self.published)
        self.required_publishers = {self.resolve_topic_name(topic): count
                                    for topic, count in REQUIRED_PUBLISHERS.items()}
        self.create_subscription(Clock, interface.CLOCK, self._on_clock, LOSSLESS)
        self.create_subscription(MuscleActivations, interface.MUSCLE_ACTIVATIONS,
                                 self._on_answer, LOSSLESS)
        self.now = None
        self.refused_clocks = 0
        self.last_clock = None
        self.settle_due = False
        self.step_due = False
        self.answers = 0
        self.answered_stamps = set()
        self.sent_at = {}  # request stamp -> monotonic time the load was published
        self.round_trips = []  # [s]
        self.recorder_status = None
        self.recorder_error = ''
        self.create_subscription(RecorderStatus, interface.RECORDER_STATUS, self._on_status, 10)
        self.index = -1
        self.step_end = None
        self.burst_left = 0
        self.done = False
        self.mvc_values = {}

    def _on_status(self, msg):
        if len(msg.topics) != len(msg.matched_publishers):
            self.get_logger().warning('recorder status with unequal lengths ignored')
            return
        self.recorder_status = dict(zip(msg.topics, msg.matched_publishers))
        if msg.error and not self.recorder_error:
            self.recorder_error = msg.error
            self.get_logger().error(f'the recorder reports: {msg.error}')

    def _recording_matched(self):
        """Return True once the recorder has matched every publisher of the run."""
        if self.recorder_status is None:
            return False
        return all(self.recorder_status.get(topic, 0) >= count
                   for topic, count in self.required_publishers.items()
                   if topic in self.recorder_status)

    def wait_ready(self, executor):
        """Block (spinning) until services and the recorder are up; resolve MVC loads."""
        deadline = time.monotonic() + STARTUP_TIMEOUT
        recorder = self.get_parameter('recorder').value
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
            services = all(c.service_is_ready() for c in (self.resume, self.pause,
                                                          self.run_until, self.mvc))
            if services and recorder in self.get_node_names() and self._recording_matched():
                break
        else:
            raise RuntimeError('simulator, allocator or recorder did not come up (or the '
                               f'recorder did not match every publisher) in '
                               f'{STARTUP_TIMEOUT:g} s; last status: {self.recorder_status}')
        for step in self.protocol.steps:
            if step.direction and step.direction not in self.mvc_values:
                self.mvc_values[step.direction] = self._compute_mvc(executor, step.direction)
            if step.direction:
                limit, unit = self.mvc_values[step.direction]
                step.load = [step.fraction * limit * u for u in unit]
        self.get_logger().info('MVC (exact, ' + self.protocol.variant + '): ' + ', '.join(
            f'{d} {v[0]:.1f}' for d, v in self.mvc_values.items()))

    def _compute_mvc(self, executor, direction):
        if direction not in MVC_DIRECTIONS:
            raise ProtocolError(f'unknown direction {direction!r}')
        unit = MVC_DIRECTIONS[direction]
        request = ComputeMvc.Request()
        d = request.direction
        d.force.x, d.force.y, d.force.z, d.torque.x, d.torque.y, d.torque.z = unit
        request.variant = self.protocol.variant
        request.method = 'exact'
        future = self.mvc.call_async(request)
        executor.spin_until_future_complete(future, timeout_sec=30.0)
        response = future.result()
        if response is None or not response.success:
            raise RuntimeError(f'MVC for {direction} failed: '
                               f'{getattr(response, "message", "no answer")}')
        return response.max_scale, unit

    def start(self, executor):
        """
        Start the protocol: it begins at the next /clock.

        In lockstep the simulator stays paused: a pause request makes a simulator that
        started paused publish its state (and /clock) at the start, so the settle phase's
        load meets it there; otherwise the simulator resumes.
        """
        client = self.pause if self.get_parameter('lockstep').value else self.resume
        if self._call(executor, client) is None:
            raise RuntimeError('simulator did not answer the start of the protocol')

    def _publish_load(self, load, stamp):
        msg = WrenchStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = 'head_cog'
        w = msg.wrench
        w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z = (
            float(v) for v in load)
        self.sent_at.setdefault((stamp.sec, stamp.nanosec), time.monotonic())
        self.load_pub.publish(msg)
        self.published[self.load_pub.topic_name] += 1

    def _on_clock(self, msg):
        if self.done or self.protocol is None:
            return
        now = msg.clock.sec + 1e-9 * msg.clock.nanosec
        reason = clock_jump(self.now, now)
        if reason:
            self.refused_clocks += 1
            if self.refused_clocks == 1 or self.refused_clocks % 100 == 0:
                self.get_logger().error(f'{reason}: ignored ({self.refused_clocks} so far)')
            return
        self.now = now
        self.last_clock = msg.clock
        if self.step_end is None:
            self.step_end = self.now + self.protocol.settle
            self.settle_due = True
            return
        if self.burst_left > 0:
            step = self.protocol.steps[self.index]
            ticks_left = max(1, round((self.step_end - self.now) * 100.0))
            count = min(-(-self.burst_left // ticks_left), self.burst_left)
            for _ in range(count):
                self._publish_load(step.load, msg.clock)
            self.burst_left -= count
        if self.now >= self.step_end - 1e-9 and not self.step_due:
            self.step_due = True

    def _on_answer(self, msg):
        self.answers += 1
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        self.answered_stamps.add(key)
        # True round trip: load published to its answer received, both on this process's
        # monotonic clock (the answer carries its request's stamp). Bursts share a stamp:
        # the first answer counts.
        if key in self.sent_at:
            self.round_trips.append(time.monotonic() - self.sent_at.pop(key))

    def _call(self, executor, client, request=None):
        """Call a simulator service (Trigger by default); return its answer, None after 10 s."""
        future = client.call_async(Trigger.Request() if request is None else request)
        executor.spin_until_future_complete(future, timeout_sec=10.0)
        return future.result()

    def _request(self, executor, load):
        """Publish one load; in lockstep, with the simulator paused until it is answered."""
        lockstep = self.get_parameter('lockstep').value
        if lockstep:
            self._call(executor, self.pause)
        stamp = self.last_clock
        self._publish_load(load, stamp)
        if not lockstep:
            return
        deadline = time.monotonic() + self.get_parameter('answer_timeout').value
        key = (stamp.sec, stamp.nanosec)
        while key not in self.answered_stamps and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        if key not in self.answered_stamps:
            print(f'experiment: no answer to the load at t = {self.now:.2f} s within '
                  f'{self.get_parameter("answer_timeout").value:g} s; going on', flush=True)
        self._run_to_step_end(executor)

    def _run_to_step_end(self, executor):
        """Let the simulator run until the current step's end and pause there (lockstep)."""
        response = self._call(executor, self.run_until,
                              RunUntil.Request(time=float(self.step_end)))
        if response is None or not response.success:
            # A step already over (a zero hold): resume as without ~/run_until.
            self.get_logger().warning(
                f'run_until {self.step_end:.4f} s refused: '
                f'{getattr(response, "message", "no answer")}; resuming')
            self._call(executor, self.resume)

    def _publish_step(self, label, index, hold):
        message = ExperimentStep(label=label, index=index, count=len(self.protocol.steps),
                                 hold=float(hold))
        if self.last_clock is not None:
            message.header.stamp = self.last_clock
        self.step_pub.publish(message)
        self.published[self.step_pub.topic_name] += 1

    def advance(self, executor):
        """Start the settle phase or the next step when they are due (main loop)."""
        if self.settle_due:
            self.settle_due = False
            self._publish_step('settle', 0, self.protocol.settle)
            self._request(executor, [0.0] * 6)
            return
        if not self.step_due:
            return
        self.step_due = False
        self.index += 1
        if self.index >= len(self.protocol.steps):
            self.done = True
            return
        step = self.protocol.steps[self.index]
        self.step_end = self.now + step.hold
        self._publish_step(step.label, self.index + 1, step.hold)
        print(f'experiment: [{self.index + 1}/{len(self.protocol.steps)}] t = {self.now:.2f} s '
              f'{step.label}', flush=True)
        if step.bad_activations:
            bad = MuscleActivations()
            bad.header.stamp = self.last_clock
            bad.name = [f'segment_{i}' for i in range(step.bad_activations)]
            bad.activation = [0.1] * step.bad_activations
            bad.force = [0.0] * step.bad_activations
            self.bad_pub.publish(bad)
            self.published[self.bad_pub.topic_name] += 1
        if step.load is not None and step.burst <= 1:
            self._request(executor, step.load)  # ends with the run to the step's end
            return
        if step.load is not None:
            self._publish_load(step.load, self.last_clock)
            self.burst_left = step.burst - 1
        if self.get_parameter('lockstep').value:
            self._run_to_step_end(executor)

    def finish(self, executor):
        """Wait for the allocator to answer every load, pause the simulator, print counts."""
        deadline = time.monotonic() + 30.0
        loads = self.published[self.load_pub.topic_name]
        while self.answers < loads and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        self._call(executor, self.pause)
        # Every node publishes its counts each COUNTS_PERIOD_S: wait for one more round, so
        # that the bag holds everybody's final bookkeeping, then add this node's own.
        end = time.monotonic() + COUNTS_PERIOD_S + 0.3
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        self.publish_counts()
        print('experiment: published ' + json.dumps(self.published, sort_keys=True),
              flush=True)
        trips = sorted(self.round_trips)
        if trips:
            summary = {'count': len(trips), 'median_ms': 1e3 * trips[len(trips) // 2],
                       'p99_ms': 1e3 * trips[min(len(trips) - 1, int(0.99 * len(trips)))],
                       'max_ms': 1e3 * trips[-1]}
            print('experiment: round trip ' + json.dumps(summary, sort_keys=True), flush=True)


def main(args=None):
    """Run one protocol and exit (0 when it completed)."""
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        refuse_duplicate_name(interface.EXPERIMENT, args=args)
        node = ExperimentRunner()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        node.wait_ready(executor)
        node.start(executor)
        while rclpy.ok() and not node.done:
            executor.spin_once(timeout_sec=0.05)
            node.advance(executor)
        node.finish(executor)
        # Delivered to the recorder before exiting (bounded: a dead recorder costs 1 s; a live
        # one on loopback acknowledges within milliseconds).
        if wait_for_acknowledgements(node):
            node.get_logger().warning('the recorder did not acknowledge every message')
        print('experiment: protocol complete', flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 130
    except DuplicateNodeError as error:
        print(f'experiment: error: {error}', file=sys.stderr, flush=True)
        code = EXIT_DUPLICATE
    except (ProtocolError, RuntimeError) as error:
        print(f'experiment: error: {error}', file=sys.stderr, flush=True)
        code = 1
    except ParameterException as error:  # a parameter outside its declared range
        print(f'experiment: error: {error}', file=sys.stderr, flush=True)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
