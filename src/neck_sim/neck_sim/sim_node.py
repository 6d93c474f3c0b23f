"""
The simulation node: the MuJoCo neck stepped with Hill muscles and the passive spine.

Names relative to the node's namespace, /neck by default (neck_sim.interface). Subscribes
/neck/muscle_activations (neck_msgs/MuscleActivations); publishes /neck/joint_states
(sensor_msgs/JointState, all 48 DOF: '{lower}_{upper}_{tx|ty|tz}' in m and m/s,
'{lower}_{upper}_{rx|ry|rz}' in rad and rad/s), /neck/head_wrench (geometry_msgs/WrenchStamped:
in isometric mode the load the head exerts on the fixture at the head COG, T1 axes; zero in
free mode), /clock (simulated time, never rewound, also not by a reset) and /neck/sim_events
(std_msgs/String: resets, refusals).
Services ~/pause, ~/resume, ~/reset (std_srvs/Trigger), ~/step (neck_msgs/StepSimulation) and
~/run_until (neck_msgs/RunUntil: resume, then pause exactly at a simulated time, after
publishing its state there). Started paused, it publishes nothing until the first ~/pause
(which then publishes the state at the start), ~/resume, ~/run_until or ~/step.
The physics is neck_sim.simulation; this node converts messages and keeps time.
"""

import json
import time

from geometry_msgs.msg import WrenchStamped
from neck_msgs.msg import MuscleActivations
from neck_msgs.srv import RunUntil, StepSimulation
from neck_sim import interface
from neck_sim.checks import complete_activation_vector, InputError
from neck_sim.node_support import (drain_subscription, LOSSLESS, publish_counts_periodically,
                                   spin_until_shutdown, to_time, UNUSABLE, USABLE,
                                   vector_to_wrench)
from neck_sim.simulation import ModelOptions, NeckModel, NeckSimulation, SimulationError
import numpy as np
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

MODES = ('isometric', 'free')
# One ~/step call blocks the node while it steps (about 1 ms of wall time per step): at
# most this many steps per call keeps every other service answered within a few seconds.
MAX_STEPS_PER_REQUEST = 2000
MIN_TIMER_PERIOD_S = 0.001  # [s] the loop's shortest wake-up period
MAX_BLOCKS_PER_TICK = 5  # publication blocks stepped in one wake-up at most (catching up)
# Activations of these statuses carry no usable pattern: keep the previous activations.


class SimNode(Node):
    """Step the dynamic neck at a real-time factor, publish its state and head load."""

    DEFAULT_NAME = interface.SIMULATOR

    def __init__(self):
        """Declare parameters, build the model, set up topics, services and the loop."""
        super().__init__(self.DEFAULT_NAME, namespace=interface.DEFAULT_NAMESPACE)
        # Ranges in the descriptors: `ros2 param set` and parameter files outside them are
        # refused by rclpy itself.
        self.declare_parameter('timestep', 1e-3, ParameterDescriptor(
            description='[s] physics timestep (implicitfast; see benchmarks/sim_speed.py)',
            read_only=True, floating_point_range=[FloatingPointRange(
                from_value=1e-5, to_value=1e-2, step=0.0)]))
        self.declare_parameter('publish_rate', 100.0, ParameterDescriptor(
            description='[Hz of simulated time] rate of joint states, head wrench and /clock',
            read_only=True, floating_point_range=[FloatingPointRange(
                from_value=1.0, to_value=1000.0, step=0.0)]))
        self.declare_parameter('real_time_factor', 1.0, ParameterDescriptor(
            description='[-] simulated s per wall s; 0 runs as fast as possible',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=100.0,
                                                     step=0.0)]))
        self.declare_parameter('fixture', 'rigid', ParameterDescriptor(
            description="isometric mode's head fixture: 'rigid' (welded, the paper's) or "
                        "'vertical_free' (welded to a carriage free along z)", read_only=True))
        self.declare_parameter('mode', 'isometric', ParameterDescriptor(
            description="'isometric' (skull welded at the head COG) or 'free'; changing it "
                        'resets the simulation'))
        self.declare_parameter('start_paused', False, ParameterDescriptor(
            description='start paused (use ~/step or ~/resume)', read_only=True))
        timestep = self.get_parameter('timestep').value
        self.sim = NeckSimulation(NeckModel(ModelOptions(
            timestep=timestep, fixture=self.get_parameter('fixture').value)))
        self.names = self.sim.neck.muscle_names
        self.dof_names = self.sim.neck.dof_names[self.sim.neck.neck_dofs]
        self.mode = self._checked_mode(self.get_parameter('mode').value)
        self.sim.set_fixture(self.mode == 'isometric')
        rate = self.get_parameter('publish_rate').value
        self.steps_per_publish = max(1, int(round(1.0 / (rate * timestep))))
        self._block_s = self.steps_per_publish * timestep  # [s] simulated, one publication
        self.paused = bool(self.get_parameter('start_paused').value)
        self.refused = 0
        self.resets = 0
        # /clock never goes backwards: a reset restarts the physics at t = 0 but the
        # published time continues (every other node runs on use_sim_time).
        self._clock_offset = 0.0
        self.joint_pub = self.create_publisher(JointState, interface.JOINT_STATES, LOSSLESS)
        self.wrench_pub = self.create_publisher(WrenchStamped, interface.HEAD_WRENCH, LOSSLESS)
        self.clock_pub = self.create_publisher(Clock, interface.CLOCK, LOSSLESS)
        self.event_pub = self.create_publisher(String, interface.SIM_EVENTS, LOSSLESS)
        # Counts per resolved topic name (as in the bag), for the completeness check.
        self.published = {p.topic_name: 0 for p in (self.joint_pub, self.wrench_pub,
                                                    self.clock_pub, self.event_pub)}
        self.publish_counts = publish_counts_periodically(self, self.published)
        self.activation_subscription = self.create_subscription(
            MuscleActivations, interface.MUSCLE_ACTIVATIONS, self._receive_activations,
            LOSSLESS)
        self.create_service(Trigger, interface.SIM_PAUSE, self._on_pause)
        self.create_service(Trigger, interface.SIM_RESUME, self._on_resume)
        self.create_service(Trigger, interface.SIM_RESET, self._on_reset)
        self.create_service(StepSimulation, interface.SIM_STEP, self._on_step)
        self.create_service(RunUntil, interface.SIM_RUN_UNTIL, self._on_run_until)
        self.stop_at = None  # [s] simulated (clock) time at which to pause, from ~/run_until
        self.add_on_set_parameters_callback(self._on_parameters)
        self._rtf = float(self.get_parameter('real_time_factor').value)
        self._restart_pacing()
        self._last_report = time.monotonic()
        self.timer = None
        self._start_timer()
        if not self.paused:
            self._publish()
        self.get_logger().info(
            f'{len(self.names)} muscles, nv = {self.sim.model.nv}, mode {self.mode}, '
            f'dt = {timestep:g} s, real-time factor {self._rtf:g}'
            + (' (paused)' if self.paused else ''))

    def _checked_mode(self, mode):
        if mode not in MODES:
            raise ValueError(f'mode must be one of {MODES}, got {mode!r}')
        return mode

    def _on_parameters(self, parameters):
        for parameter in parameters:
            if parameter.name == 'real_time_factor':
                if not (isinstance(parameter.value, float) and parameter.value >= 0.0):
                    return SetParametersResult(successful=False,
                                               reason='real_time_factor must be a float >= 0')
                self._rtf = parameter.value
                self._restart_pacing()
                self._start_timer()
            elif parameter.name == 'mode':
                try:
                    self.mode = self._checked_mode(parameter.value)
                except ValueError as error:
                    return SetParametersResult(successful=False, reason=str(error))
                self._reset(f'mode changed to {self.mode}')
        return SetParametersResult(successful=True)

    def _event(self, text, error=False):
        # rclpy refuses two severities from one call site: keep them on separate lines.
        if error:
            self.get_logger().error(text)
        else:
            self.get_logger().info(text)
        self.event_pub.publish(String(data=f't={self.clock_time:.4f} {text}'))
        self.published[self.event_pub.topic_name] += 1

    def _receive_activations(self, msg):
        # Each waiting message in turn, with no step between them: every one is checked and
        # counted, the last usable one is what the next step applies.
        self._on_activations(msg)
        drain_subscription(self.activation_subscription,
                           lambda waiting, _info: self._on_activations(waiting))

    def _on_activations(self, msg):
        if msg.status in UNUSABLE:
            self._event(f'activations with status {msg.status} ignored: '
                        f'{msg.status_message[:200]}')
            return
        if msg.status not in USABLE:
            self.refused += 1
            self._event(f'activations refused: undefined status {msg.status}', error=True)
            return
        try:
            self.sim.set_activation(complete_activation_vector(msg.name, msg.activation,
                                                               self.names, msg.force))
        except InputError as error:
            self.refused += 1
            self._event(f'activations refused: {error}', error=True)

    @property
    def clock_time(self):
        """Return the published simulated time [s]: physics time plus earlier runs."""
        return self._clock_offset + self.sim.time

    def _reset(self, why):
        self._clock_offset += self.sim.time + self.sim.model.opt.timestep
        self.sim.reset()
        self.sim.set_fixture(self.mode == 'isometric')
        self.resets += 1
        self._restart_pacing()
        self._event(f'reset: {why}')
        self._publish()

    def _advance(self, steps):
        try:
            self.sim.step(steps)
        except SimulationError as error:
            activation = self.sim.activation
            self.sim.activation = activation * 0.0
            self._reset(f'{error}; activations set to zero')

    def _start_timer(self):
        """(Re)start the loop's timer: one wake-up per publication block of wall time."""
        # Each wake-up costs the executor a wait-set rebuild (about 0.4 ms in rclpy): at one
        # per 1 ms step that was almost half a core on top of the physics. Waking once per
        # block (10 steps at the defaults) and stepping every block that is due keeps the
        # pacing and the publication rate. As fast as possible (factor 0), or blocks shorter
        # than 1 ms of wall time, wake every 1 ms.
        period = self._block_s / self._rtf if self._rtf > 0.0 else 0.0
        if self.timer is not None:
            self.destroy_timer(self.timer)
        self.timer = self.create_timer(max(period, MIN_TIMER_PERIOD_S), self._tick)

    def _tick(self):
        if self.paused:
            return
        blocks = 1
        if self._rtf > 0.0:
            # Every block whose middle is due (so the physics leads the wall clock by at most
            # half a block), at most MAX_BLOCKS_PER_TICK: a slow machine falls behind instead
            # of never answering its services.
            due = self._sim_start + (time.monotonic() - self._wall_start) * self._rtf
            blocks = min(int((due - self.sim.time) / self._block_s + 0.5), MAX_BLOCKS_PER_TICK)
        for _ in range(blocks):
            steps = self.steps_per_publish
            if self.stop_at is not None:
                steps = min(steps, self._steps_until(self.stop_at))
            if steps > 0:
                self._advance(steps)
                self._publish()
            if self.stop_at is not None and self._steps_until(self.stop_at) <= 0:
                self.paused, self.stop_at = True, None  # at the requested time exactly
                break
        now = time.monotonic()
        if now - self._last_report > 10.0:
            achieved = (self.sim.time - self._sim_start) / max(now - self._wall_start, 1e-9)
            self.get_logger().info(f't = {self.sim.time:.2f} s, real-time factor '
                                   f'{achieved:.2f}')
            self._last_report = now

    def _publish(self):
        stamp = to_time(self.clock_time)
        self.clock_pub.publish(Clock(clock=stamp))
        state = JointState()
        state.header.stamp = stamp
        state.header.frame_id = 't1'
        state.name = self.dof_names
        neck = self.sim.neck.neck_dofs
        state.position = self.sim.data.qpos[neck].tolist()
        state.velocity = self.sim.data.qvel[neck].tolist()
        self.joint_pub.publish(state)
        force, moment = self.sim.fixture_wrench()
        wrench = WrenchStamped()
        wrench.header.stamp = stamp
        wrench.header.frame_id = 'head_cog'
        wrench.wrench = vector_to_wrench(np.concatenate([force, moment]))
        self.wrench_pub.publish(wrench)
        for publisher in (self.clock_pub, self.joint_pub, self.wrench_pub):
            self.published[publisher.topic_name] += 1

    def _restart_pacing(self):
        """Pace the physics against the wall clock from now on (after a pause, reset, rate)."""
        self._wall_start, self._sim_start = time.monotonic(), self.sim.time

    def _steps_until(self, clock_time):
        """Return the physics steps from now to the simulated (clock) time `clock_time` [s]."""
        return int(round((clock_time - self.clock_time) / self.sim.model.opt.timestep))

    def _on_run_until(self, request, response):
        steps = self._steps_until(request.time) if np.isfinite(request.time) else 0
        if steps <= 0:
            response.success, response.message = False, (
                f'time {request.time} s is not after the simulated time now '
                f'({self.clock_time:.4f} s)')
        else:
            self.stop_at = float(request.time)
            self.paused = False
            self._restart_pacing()
            response.success, response.message = True, (
                f'running from t = {self.clock_time:.4f} s until t = {self.stop_at:.4f} s '
                f'({steps} steps)')
        response.time = self.clock_time
        return response

    def _on_pause(self, _request, response):
        self.paused = True
        self.stop_at = None
        if self.published[self.clock_pub.topic_name] == 0:
            # Started paused, nothing published yet: the state (and /clock) at the start, so
            # that a lockstep experiment can stamp its first load with that time.
            self._publish()
        response.success, response.message = True, f'paused at t = {self.clock_time:.4f} s'
        return response

    def _on_resume(self, _request, response):
        self.paused = False
        self.stop_at = None
        self._restart_pacing()
        response.success, response.message = True, f'resumed at t = {self.clock_time:.4f} s'
        return response

    def _on_reset(self, _request, response):
        self._reset('requested')
        response.success, response.message = True, (
            f'reset to the neutral posture; simulated time continues at t = '
            f'{self.clock_time:.4f} s')
        return response

    def _on_step(self, request, response):
        if not 0 < request.steps <= MAX_STEPS_PER_REQUEST:
            response.success, response.message = False, (
                f'steps must be in [1, {MAX_STEPS_PER_REQUEST}] (the node answers nothing '
                'else while it steps); call again for more')
        else:
            self._advance(int(request.steps))
            self._publish()
            response.success, response.message = True, f'{request.steps} steps'
        response.time = self.clock_time
        return response

    def report(self):
        """Print the published counts (for bag completeness checks) and refusals."""
        print('neck_simulator: published ' + json.dumps(self.published, sort_keys=True)
              + f' refused {self.refused} resets {self.resets} t {self.clock_time:.3f}',
              flush=True)


def main(args=None):
    """Run the simulation node until SIGINT/SIGTERM."""
    return spin_until_shutdown(SimNode, args=args, on_exit=SimNode.report,
                               name=SimNode.DEFAULT_NAME)
