"""
The allocator node: desired head loads in, 258 muscle activations out, MVC on request.

Subscribes /neck/desired_head_load (geometry_msgs/WrenchStamped: the load the head applies to
the environment, T1 axes; frame_id 'head_cog' (at the head COG) or 't1' (at the T1 origin,
converted), any other frame answered INVALID_INPUT with the reason), publishes
/neck/muscle_activations (neck_msgs/MuscleActivations); its side node <name>_mvc, in the same
process and namespace, serves /neck/compute_mvc (neck_msgs/srv/ComputeMvc). Every load gets
an answer: bad loads INVALID_INPUT, loads beyond the model's strength INFEASIBLE with the
activations of the largest feasible fraction. The solving is neck_muscle_allocator.allocator;
this node only converts.
"""

import collections
import json
import threading

from geometry_msgs.msg import WrenchStamped
from neck_msgs.msg import MuscleActivations
from neck_msgs.srv import ComputeMvc
from neck_muscle_allocator import allocator
from neck_muscle_allocator.static_model import (STATIC_MODEL_FILE, StaticModel,
                                                StaticModelError)
from neck_muscle_allocator.wire import MuscleActivationsWriter
from neck_sim import interface
from neck_sim.node_support import (drain_subscription, LOSSLESS, publish_counts_periodically,
                                   SequenceGaps, spin_until_shutdown, vector_to_wrench,
                                   wrench_to_vector)
import numpy as np
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
import rclpy
from rclpy.node import Node

LOAD_POLICIES = ('queue', 'keep_latest')
STATUS_CODES = {allocator.STATUS_OK: MuscleActivations.STATUS_OK,
                allocator.STATUS_INFEASIBLE: MuscleActivations.STATUS_INFEASIBLE,
                allocator.STATUS_INVALID: MuscleActivations.STATUS_INVALID_INPUT,
                allocator.STATUS_SOLVER_ERROR: MuscleActivations.STATUS_SOLVER_ERROR}


class AllocatorNode(Node):
    """Thin ROS wrapper around MuscleAllocator."""

    DEFAULT_NAME = interface.ALLOCATOR
    # Configuration errors spin_until_shutdown reports in one line (exit 1).
    STARTUP_ERRORS = (StaticModelError, allocator.AllocatorInputError)

    def __init__(self):
        """Declare the parameters, load the static model, set up topics and the service."""
        super().__init__(self.DEFAULT_NAME, namespace=interface.DEFAULT_NAMESPACE)
        self.declare_parameter('static_model_file', str(STATIC_MODEL_FILE), ParameterDescriptor(
            description='static model .npz (python -m neck_muscle_allocator.static_model)',
            read_only=True))
        self.declare_parameter('variant', 'full', ParameterDescriptor(
            description="equilibrium rows enforced: 'full' (21) or 't1c7' (3)"))
        self.declare_parameter('tolerance', 0.01, ParameterDescriptor(
            description='[-] allowed residual per row, as a fraction of |M_des|',
            floating_point_range=[FloatingPointRange(from_value=1e-4, to_value=0.5,
                                                     step=0.0)]))
        self.declare_parameter('caps', [''], ParameterDescriptor(
            description="activation caps 'group:value' ('scapular:0.3'); [''] for none"))
        self.declare_parameter('solver', 'dual_newton', ParameterDescriptor(
            description="'dual_newton' (fast path, proxsuite fallback) or 'proxqp'"))
        self.declare_parameter('warm_up_loads', allocator.DEFAULT_WARM_UP_LOADS,
                               ParameterDescriptor(
                                   description='random loads within strength solved at start '
                                               'and after a settings change, so that a load '
                                               'unlike the last starts near its answer (0: '
                                               'none; answers do not depend on it)',
                                   integer_range=[IntegerRange(from_value=0, to_value=10000,
                                                               step=1)],
                                   read_only=True))
        self.declare_parameter('load_policy', 'queue', ParameterDescriptor(
            description="'queue': every load solved in order; 'keep_latest': a load that "
                        'waits while a newer one arrives is answered STATUS_SKIPPED unsolved',
            read_only=True))
        self.load_policy = self.get_parameter('load_policy').value
        if self.load_policy not in LOAD_POLICIES:
            raise allocator.AllocatorInputError(
                f'load_policy must be one of {", ".join(LOAD_POLICIES)}, got '
                f'{allocator.capped(self.load_policy)}')
        self.model = StaticModel.load(self.get_parameter('static_model_file').value)
        # Answers are published as their wire bytes, the names encoded once (neck_muscle_
        # allocator.wire: rclpy's conversion of a 258-name message costs 0.2 ms an answer).
        self.writer = MuscleActivationsWriter(self.model.muscle_names)
        self.solver = self._make_solver({})
        self.add_on_set_parameters_callback(self._on_parameters)
        self.publisher = self.create_publisher(MuscleActivations, interface.MUSCLE_ACTIVATIONS,
                                               LOSSLESS)
        # Loads here, MVC requests on a side node spun by a thread of its own: a load is never
        # queued behind an MVC sweep (which builds its own MuscleAllocator, so the two share
        # only the read-only static model), and each node keeps rclpy's single-threaded
        # executor (its multi-threaded one costs about 0.5 ms a callback). Loads stay in order.
        self.skipped = 0
        self._waiting = collections.deque()
        self._wake = threading.Condition()
        self._running = True
        if self.load_policy == 'keep_latest':
            # The subscription only takes the load in; a worker solves the newest waiting
            # one and answers the older ones STATUS_SKIPPED at once.
            self._worker = threading.Thread(target=self._work, daemon=True)
            self._worker.start()
        self.load_subscription = self.create_subscription(
            WrenchStamped, interface.DESIRED_HEAD_LOAD,
            self._receive_load, LOSSLESS)
        # Loads lost before they arrived (a sender's history overwrote them unacknowledged):
        # gaps in the DDS publication sequence numbers of the load topic's single publisher.
        self.load_gaps = SequenceGaps()
        # The side node takes this node's namespace (a `__ns` remap moves both) and its name
        # plus '_mvc'; it ignores the command line's other remaps, which name this node.
        self.mvc_node = rclpy.create_node(f'{self.get_name()}_mvc',
                                          namespace=self.get_namespace(),
                                          context=self.context, use_global_arguments=False)
        self.mvc_service = self.mvc_node.create_service(ComputeMvc, interface.COMPUTE_MVC,
                                                        self._on_mvc)
        self.side_nodes = (self.mvc_node,)
        self.answered = 0
        self.published = {self.publisher.topic_name: 0}
        self.publish_counts = publish_counts_periodically(self, self.published)
        self.get_logger().info(
            f'static model {self.model.model_hash[:12]}: {len(self.model.muscle_names)} '
            f'segments, variant {self.solver.variant}; listening on '
            f'{self.load_subscription.topic_name}')

    def _settings(self, overrides):
        values = {name: self.get_parameter(name).value
                  for name in ('variant', 'tolerance', 'caps', 'solver')}
        values.update(overrides)
        return values

    def _make_solver(self, overrides):
        values = self._settings(overrides)
        caps = allocator.parse_caps([c for c in values['caps'] if c])
        solver = allocator.MuscleAllocator(self.model, values['variant'], values['tolerance'],
                                           caps, values['solver'])
        solver.warm_up(self.get_parameter('warm_up_loads').value)
        return solver

    def _on_parameters(self, parameters):
        overrides = {p.name: p.value for p in parameters
                     if p.name in ('variant', 'tolerance', 'caps', 'solver')}
        if not overrides:
            return SetParametersResult(successful=True)
        try:
            self.solver = self._make_solver(overrides)
        except (allocator.AllocatorInputError, TypeError, ValueError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        self.get_logger().info(f'allocator settings changed: {overrides}')
        return SetParametersResult(successful=True)

    def _on_load(self, msg):
        try:
            load = allocator.load_at_head_cog(wrench_to_vector(msg.wrench),
                                              msg.header.frame_id, self.model.head_cog)
        except allocator.AllocatorInputError as error:
            zeros = np.zeros(len(self.model.muscle_names))
            result = allocator.Allocation(allocator.STATUS_INVALID, zeros, zeros,
                                          wrench_to_vector(msg.wrench), 0.0, 0.0,
                                          float('nan'), float('nan'), 0.0, str(error))
        else:
            result = self.solver.allocate(load[:3], load[3:])
        if result.status != allocator.STATUS_OK:
            self.get_logger().warning(f'load {wrench_to_vector(msg.wrench).tolist()}: '
                                      f'{result.status}: {result.message}')
        self.publisher.publish(self.answer_bytes(result, msg))
        self.answered += 1
        self.published[self.publisher.topic_name] = self.answered

    def _receive_load(self, msg):
        """Handle this load and the ones already waiting behind it (drain_subscription)."""
        # The executor passes no message info (the EventsExecutor cannot): this one counts as
        # received unnumbered, the ones drained behind it come with their numbers.
        self.load_gaps.observe_unnumbered()
        self._solve_or_take(msg)
        drain_subscription(self.load_subscription, self._handle_load)

    def _handle_load(self, msg, info):
        """Count loads lost on the way (sequence gaps), then solve or take the load."""
        self._count_gap(info.get('publication_sequence_number'))
        self._solve_or_take(msg)

    def _solve_or_take(self, msg):
        if self.load_policy == 'queue':
            self._on_load(msg)
        else:
            self._take_load(msg)

    def _count_gap(self, sequence):
        before = self.lost_loads
        if self.load_gaps.observe(sequence, self.load_subscription.get_publisher_count()):
            if before == 0 or self.lost_loads // 1000 > before // 1000:
                self.get_logger().warning(
                    f'{self.lost_loads} loads lost before they reached the allocator (gaps in '
                    "the publisher's sequence numbers: its history overwrote them)")

    @property
    def lost_loads(self):
        """Return how many loads were published but never reached this node."""
        return self.load_gaps.missed

    def _take_load(self, msg):
        with self._wake:
            self._waiting.append(msg)
            self._wake.notify()

    def _work(self):
        while self._running:
            with self._wake:
                while self._running and not self._waiting:
                    self._wake.wait(0.1)
                pending = list(self._waiting)
                self._waiting.clear()
            if not pending:
                continue
            for stale in pending[:-1]:
                self.publisher.publish(self.skipped_bytes(stale))
                self.skipped += 1
                self.answered += 1
                self.published[self.publisher.topic_name] = self.answered
            self._on_load(pending[-1])

    def skipped_bytes(self, request):
        """Return the serialized STATUS_SKIPPED answer to a load superseded before its solve."""
        stamp = request.header.stamp
        nan = float('nan')
        return self.writer.serialize(
            (stamp.sec, stamp.nanosec), 'head_cog', (), (), wrench_to_vector(request.wrench),
            MuscleActivations.STATUS_SKIPPED,
            'skipped: a newer load arrived first (load_policy keep_latest)', nan, nan, nan, 0.0)

    def stop_worker(self):
        """Stop the keep-latest worker (it answers what it holds first)."""
        self._running = False
        with self._wake:
            self._wake.notify()

    def answer_bytes(self, result, request):
        """Return the serialized MuscleActivations answer of an Allocation for `request`."""
        stamp = request.header.stamp
        return self.writer.serialize(
            (stamp.sec, stamp.nanosec), 'head_cog', result.activation, result.force,
            wrench_to_vector(request.wrench), STATUS_CODES[result.status], result.message,
            float(result.feasible_scale), float(result.cost), float(result.residual),
            float(result.solve_time))

    def report(self):
        """Print the published count (for bag completeness checks) and the skipped loads."""
        self.stop_worker()
        print('neck_muscle_allocator: published '
              + json.dumps({self.publisher.topic_name: self.answered}), flush=True)
        if self.load_policy == 'keep_latest':
            print(f'neck_muscle_allocator: {self.skipped} loads skipped (keep_latest)',
                  flush=True)
        if self.lost_loads:
            print(f'neck_muscle_allocator: {self.lost_loads} loads lost before they arrived',
                  flush=True)

    def _on_mvc(self, request, response):
        try:
            overrides = {'variant': request.variant or self.solver.variant}
            caps = dict(zip(request.capped_groups, request.group_caps))
            if len(request.capped_groups) != len(request.group_caps):
                raise allocator.AllocatorInputError('capped_groups and group_caps differ in '
                                                    'length')
            solver = allocator.MuscleAllocator(
                self.model, overrides['variant'], self.solver.tolerance, caps)
            direction = solver.unit_direction(wrench_to_vector(request.direction))
            limit, at_limit = solver.mvc(direction, request.method or 'exact')
            loads_solver = self.solver
            if (solver.variant == loads_solver.variant
                    and solver.tolerance == loads_solver.tolerance
                    and np.array_equal(solver.upper, loads_solver.upper)):
                # The same problem as the loads': a load at this MVC is then known to be at
                # the limit before it is solved (StrengthEnvelope; thread-safe).
                for entry in solver.envelope.entries():
                    loads_solver.envelope.add(*entry)
        except allocator.AllocatorInputError as error:
            response.success = False
            response.message = str(error)
            return response
        load = direction * limit
        response.success = True
        response.message = f'{request.method or "exact"}: {at_limit.status}'
        response.max_load = vector_to_wrench(load)
        response.max_scale = float(limit)
        t1c7 = self.model.load_map[:3] @ load
        response.t1c7_moment = float(np.linalg.norm(t1c7))
        response.name = list(self.model.muscle_names)
        response.activation = at_limit.activation.tolist()
        return response


def main(args=None):
    """Run the allocator node until SIGINT/SIGTERM."""
    return spin_until_shutdown(AllocatorNode, args=args, on_exit=AllocatorNode.report,
                               name=AllocatorNode.DEFAULT_NAME)
