"""
The validator node: static vs dynamic steady-state head loads, and the run's bag.

It is a Recorder (every configured topic goes into the bag, raw, with the bag tools) that
also watches /neck/experiment_step (neck_msgs/ExperimentStep), /neck/desired_head_load,
/neck/muscle_activations and /neck/head_wrench. After each activation change it waits for
the isometric head load to settle (neck_bringup.validation.SteadyStateDetector, in simulated
time) and publishes neck_msgs/SteadyStateComparison on /neck/steady_state_comparison:
requested load, the static model's load for the applied activations, the measured load and
their deviations. A desired load that gets no activations within `gap_timeout` (e.g. the
allocator is down) is reported as a gap; an INFEASIBLE answer is compared against its
scaled load and noted.
"""

import json

from geometry_msgs.msg import WrenchStamped
from neck_bringup import validation
from neck_bringup.recorder_node import Recorder, run_recording_node
from neck_msgs.msg import ExperimentStep, MuscleActivations, SteadyStateComparison
from neck_muscle_allocator.static_model import STATIC_MODEL_FILE, StaticModel
from neck_sim import interface
from neck_sim.checks import complete_activation_vector, InputError
from neck_sim.node_support import (LOSSLESS, publish_counts_periodically, stamp_seconds,
                                   to_time, UNUSABLE, USABLE, vector_to_wrench,
                                   wrench_to_vector)
import numpy as np
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType

MAX_LABEL_CHARS = 80
MAX_NOTE_CHARS = 500
WRENCH_SOURCE_CHECK_S = 0.5


class Validator(Recorder):
    """Record the run and compare steady-state head loads with the static model."""

    DEFAULT_NAME = interface.VALIDATOR

    def __init__(self):
        """Declare the validation parameters on top of the recorder's."""
        super().__init__(self.DEFAULT_NAME)
        try:
            self._set_up()
        except Exception:
            self.discard_bag()  # a refused parameter or model leaves no empty bag behind
            raise

    def _set_up(self):
        self.declare_parameter('static_model_file', str(STATIC_MODEL_FILE), ParameterDescriptor(
            description='static model .npz the allocator uses', read_only=True))
        self.declare_parameter('tolerance', 0.05, ParameterDescriptor(
            description='[-] pass threshold on the relative deviation along the request',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1.0)]))
        self.declare_parameter('simulator_node', interface.SIMULATOR, ParameterDescriptor(
            description='name of the node whose /neck/head_wrench is compared; wrenches '
            'while any other node publishes there are flagged', read_only=True))
        self.declare_parameter('window', 0.1, ParameterDescriptor(
            description='[s] steady-state window (simulated time)', read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.001, to_value=10.0)]))
        self.declare_parameter('max_wait', 1.0, ParameterDescriptor(
            description='[s] longest wait for steady state (simulated time)', read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.001, to_value=600.0)]))
        self.declare_parameter('gap_timeout', 0.5, ParameterDescriptor(
            description='[s] simulated time without activations after a load = a gap',
            read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.001, to_value=600.0)]))
        self.static = StaticModel.load(self.get_parameter('static_model_file').value)
        self.detector = validation.SteadyStateDetector(self.get_parameter('window').value,
                                                       self.get_parameter('max_wait').value)
        self.gap_timeout = self.get_parameter('gap_timeout').value
        self.label = ''
        self.requested = np.zeros(6)
        self.request_time = None  # sim time of a load still waiting for activations
        self.activation = None
        self.static_load = np.zeros(6)
        self.note = ''
        self.now = 0.0
        self.rejected_wrenches = 0
        self.answered_stamp = None  # header stamp of the last answer (= its request's stamp)
        self.comparison_pub = self.create_publisher(
            SteadyStateComparison, interface.STEADY_STATE_COMPARISON, LOSSLESS)
        self.published = {self.comparison_pub.topic_name: 0}
        self.publish_counts = publish_counts_periodically(self, self.published)
        self.create_subscription(ExperimentStep, interface.EXPERIMENT_STEP, self._on_step,
                                 LOSSLESS)
        self.create_subscription(WrenchStamped, interface.DESIRED_HEAD_LOAD, self._on_request,
                                 LOSSLESS)
        self.create_subscription(MuscleActivations, interface.MUSCLE_ACTIVATIONS,
                                 self._on_activations, LOSSLESS)
        self.wrench_subscription = self.create_subscription(
            WrenchStamped, interface.HEAD_WRENCH, self._on_wrench, LOSSLESS)
        self.foreign_wrench_sources = []
        self.create_timer(WRENCH_SOURCE_CHECK_S, self._check_wrench_sources,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _check_wrench_sources(self):
        """Remember the publishers of /neck/head_wrench that are not the simulator."""
        simulator = self.get_parameter('simulator_node').value
        foreign = sorted({f'{info.node_namespace.rstrip("/")}/{info.node_name}'
                          for info in self.get_publishers_info_by_topic(
                              self.wrench_subscription.topic_name)
                          if info.node_name != simulator})
        if foreign and foreign != self.foreign_wrench_sources:
            self.get_logger().error(f'{self.wrench_subscription.topic_name} has publishers '
                                    f'other than the simulator: {", ".join(foreign)}; '
                                    'comparisons flagged')
        self.foreign_wrench_sources = foreign

    def _on_step(self, msg):
        self.label = msg.label[:MAX_LABEL_CHARS]

    def _on_request(self, msg):
        self.requested = wrench_to_vector(msg.wrench)
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        # The answer (stamped with its request's stamp) can overtake the request: the two
        # come from different nodes on different topics. Then no answer is missing.
        self.request_time = None if stamp == self.answered_stamp else self.now

    def _on_activations(self, msg):
        self.request_time = None
        self.answered_stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        # Exactly the simulator's rules (neck_sim.sim_node, neck_sim.checks): what it ignores
        # or refuses is not compared.
        if msg.status in UNUSABLE:
            self.note = f'status {msg.status}: {msg.status_message[:200]}'
            return
        if msg.status not in USABLE:
            self.note = f'activations with undefined status {msg.status} ignored'
            return
        try:
            self.activation = complete_activation_vector(msg.name, msg.activation,
                                                         self.static.muscle_names, msg.force)
        except InputError as error:
            self.note = f'activations refused, as by the simulator: {str(error)[:200]}'
            return
        self.note = ('INFEASIBLE: ' + msg.status_message
                     if msg.status == MuscleActivations.STATUS_INFEASIBLE else '')
        self.static_load = validation.static_model_load(wrench_to_vector(msg.requested_head_load),
                                                        msg.feasible_scale)
        self.detector.restart(self.now)

    def _on_wrench(self, msg):
        now = stamp_seconds(msg.header.stamp)
        measured = wrench_to_vector(msg.wrench)
        if not (np.all(np.isfinite(measured)) and np.isfinite(now) and now >= self.now):
            self.rejected_wrenches += 1
            if self.rejected_wrenches == 1 or self.rejected_wrenches % 1000 == 0:
                self.get_logger().error(f'head wrench refused ({self.rejected_wrenches} so far):'
                                        ' non-finite values or a stamp going backwards')
            return
        self.now = now
        if self.request_time is not None and self.now - self.request_time > self.gap_timeout:
            self._publish(validation.SettledLoad(False, self.now, 0.0, measured),
                          np.zeros(6), f'gap: no activations {self.gap_timeout:g} s after '
                          'the load (allocator down?)')
            self.request_time = None
            return
        result = self.detector.add(self.now, measured)
        if result is not None:
            self._publish(result, self.static_load, self.note)

    def _publish(self, result, static, note):
        figures = validation.compare(self.requested, static, result.load)
        msg = SteadyStateComparison()
        msg.header.stamp = to_time(result.time)
        msg.header.frame_id = 'head_cog'
        msg.label = self.label
        msg.requested_load = vector_to_wrench(self.requested)
        msg.static_model_load = vector_to_wrench(static)
        msg.measured_load = vector_to_wrench(result.load)
        msg.deviation = [float(v) for v in figures['deviation']]
        msg.relative_force_deviation = float(figures['relative_force_deviation'])
        msg.relative_moment_deviation = float(figures['relative_moment_deviation'])
        msg.relative_deviation = float(figures['relative_deviation'])
        msg.settling_time = float(result.settling_time)
        msg.settled = bool(result.settled)
        msg.tolerance = float(self.get_parameter('tolerance').value)
        msg.passed = bool(result.settled and figures['relative_deviation'] <= msg.tolerance)
        if self.foreign_wrench_sources:
            msg.passed = False
            note = (f'head wrench also published by {", ".join(self.foreign_wrench_sources)}'
                    f'; {note}')[:MAX_NOTE_CHARS]
        msg.note = note
        self.comparison_pub.publish(msg)
        self.published[self.comparison_pub.topic_name] += 1
        self.get_logger().info(
            f'{self.label or "-"}: static {np.round(static, 2).tolist()} measured '
            f'{np.round(result.load, 2).tolist()} deviation {figures["relative_deviation"]:.2%}'
            f'{" (unsettled)" if not result.settled else ""} {note}')

    def report(self):
        """Print the published counts (for the bag completeness check)."""
        print('validator: published ' + json.dumps(self.published, sort_keys=True), flush=True)


def main(args=None):
    """Run the validator (and its recording) until SIGINT/SIGTERM."""
    run_recording_node(Validator, args=args)
