"""
The simulator and allocator nodes over ROS: services, parameters, answers to bad input.

Both nodes run through the runner (`neck-run node ...`) in a domain of the test's own; a
probe node in the test process calls their services and reads their topics.
"""

import math
import pathlib
import time

from geometry_msgs.msg import WrenchStamped
from neck_bringup.testing import start_runner
from neck_msgs.msg import MuscleActivations
from neck_msgs.srv import ComputeMvc, StepSimulation
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                 reliability=ReliabilityPolicy.RELIABLE)


def call(probe, srv_type, name, request, timeout=30.0, attempts=1):
    """
    Call a service from the probe and return the response (raises on time-out).

    attempts > 1 (idempotent services only): send the request again when no answer came
    within timeout / attempts. A first call right after discovery can lose its answer (the
    server has not yet matched the client's reply reader: a CI run saw reset unanswered for
    30 s).
    """
    client = probe.node.create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=timeout), f'{name} not available'
    for _ in range(attempts):
        future = client.call_async(request)
        deadline = time.monotonic() + timeout / attempts
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.02)
        if future.done():
            return future.result()
    raise AssertionError(f'{name}: no answer in {timeout:g} s ({attempts} requests)')


@pytest.fixture
def simulator(domain_id, processes):
    """The simulator node, paused at start (parameters from the validation config)."""
    config = pathlib.Path(__file__).resolve().parents[1] / 'config' / 'validation.yaml'
    process = start_runner(['node', 'neck_sim', 'simulator', '--name', 'neck_simulator',
                            '--params', str(config)], domain_id, name='simulator')
    processes.append(process)
    return process


def test_paused_simulator_steps_deterministically(simulator, probe):
    """step(100) twice from reset: the same joint state, 100 dt later; time never rewinds."""
    probe.subscribe('/neck/joint_states', JointState, QOS)
    states = []
    for _ in range(2):
        before = len(probe.received['/neck/joint_states'])
        assert call(probe, Trigger, '/neck/neck_simulator/reset', Trigger.Request(),
                    attempts=6).success
        at_reset = probe.wait_for('/neck/joint_states', before + 1)[-1].header.stamp
        reset_time = at_reset.sec + 1e-9 * at_reset.nanosec
        before = len(probe.received['/neck/joint_states'])
        response = call(probe, StepSimulation, '/neck/neck_simulator/step',
                        StepSimulation.Request(steps=100))
        assert response.success and response.time == pytest.approx(reset_time + 0.1)
        messages = probe.wait_for('/neck/joint_states', before + 1)
        states.append(list(messages[-1].position))
        assert len(messages[-1].name) == 48
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
              for m in probe.received['/neck/joint_states']]
    assert states[0] == states[1]
    assert all(later > earlier for earlier, later in zip(stamps, stamps[1:])), \
        'simulated time went backwards across a reset'
    bad = call(probe, StepSimulation, '/neck/neck_simulator/step',
               StepSimulation.Request(steps=0))
    assert not bad.success
    # 2^31 - 1 steps would block the node for weeks: refused, and the node still answers.
    huge = call(probe, StepSimulation, '/neck/neck_simulator/step',
                StepSimulation.Request(steps=2**31 - 1))
    assert not huge.success and 'steps must be in' in huge.message
    assert call(probe, Trigger, '/neck/neck_simulator/reset', Trigger.Request()).success


def test_simulator_runs_until_a_time_and_pauses_there(simulator, probe):
    """~/run_until: /clock up to that time exactly, nothing after it; bad times refused."""
    from neck_msgs.srv import RunUntil
    from rosgraph_msgs.msg import Clock
    probe.subscribe('/clock', Clock, QOS)
    # Started paused: the first pause publishes the state at the start.
    assert call(probe, Trigger, '/neck/neck_simulator/pause', Trigger.Request(),
                attempts=6).success
    start = probe.wait_for('/clock', 1)[-1].clock
    start = start.sec + 1e-9 * start.nanosec
    target = start + 0.253  # not a multiple of the 10-step publication block
    response = call(probe, RunUntil, '/neck/neck_simulator/run_until',
                    RunUntil.Request(time=target))
    assert response.success, response.message
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        last = probe.received['/clock'][-1].clock
        if last.sec + 1e-9 * last.nanosec >= target - 1e-9:
            break
        time.sleep(0.05)
    time.sleep(0.5)  # a simulator running on would publish another 0.5 s of /clock meanwhile
    times = [m.clock.sec + 1e-9 * m.clock.nanosec for m in probe.received['/clock']]
    assert times[-1] == pytest.approx(target, abs=1e-6), times[-5:]
    assert all(later > earlier for earlier, later in zip(times, times[1:]))
    for bad in (target, target - 0.1, float('nan')):
        refused = call(probe, RunUntil, '/neck/neck_simulator/run_until',
                       RunUntil.Request(time=bad))
        assert not refused.success and 'is not after the simulated time now' in \
            refused.message, refused.message
        assert refused.time == pytest.approx(target, abs=1e-6)


@pytest.fixture
def allocator_node(domain_id, processes):
    """The allocator node with its default parameters."""
    process = start_runner(['node', 'neck_muscle_allocator', 'allocator', '--name',
                            'neck_muscle_allocator'], domain_id, name='allocator')
    processes.append(process)
    return process


def _load(fx, fy=0.0, mz=0.0, frame='head_cog'):
    msg = WrenchStamped()
    msg.header.frame_id = frame
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.torque.z = fx, fy, mz
    return msg


def _set(probe, name, kind, **value):
    request = SetParameters.Request()
    request.parameters = [Parameter(name=name, value=ParameterValue(type=kind, **value))]
    return call(probe, SetParameters, '/neck/neck_muscle_allocator/set_parameters',
                request).results[0]


def test_allocator_answers_every_load_and_takes_parameters(allocator_node, probe):
    """OK, INVALID_INPUT for NaN, INFEASIBLE beyond MVC; runtime parameters are checked."""
    probe.subscribe('/neck/muscle_activations', MuscleActivations, QOS)
    publisher = probe.node.create_publisher(WrenchStamped, '/neck/desired_head_load', QOS)
    probe.wait_for_subscribers(publisher)
    call(probe, ComputeMvc, '/neck/compute_mvc', ComputeMvc.Request())  # node is up
    for msg in (_load(50.0), _load(math.nan), _load(5000.0)):
        publisher.publish(msg)
    answers = probe.wait_for('/neck/muscle_activations', 3)
    assert [a.status for a in answers] == [MuscleActivations.STATUS_OK,
                                           MuscleActivations.STATUS_INVALID_INPUT,
                                           MuscleActivations.STATUS_INFEASIBLE]
    assert len(answers[0].name) == 258 and answers[2].feasible_scale < 0.1
    assert _set(probe, 'variant', ParameterType.PARAMETER_STRING, string_value='t1c7').successful
    refused = _set(probe, 'variant', ParameterType.PARAMETER_STRING, string_value='c3')
    assert not refused.successful and 'variant' in refused.reason
    refused = _set(probe, 'caps', ParameterType.PARAMETER_STRING_ARRAY,
                   string_array_value=['biceps:0.3'])
    assert not refused.successful and 'muscle group' in refused.reason
    request = ComputeMvc.Request()
    request.direction.torque.z = 1.0
    request.variant = 't1c7'
    response = call(probe, ComputeMvc, '/neck/compute_mvc', request)
    assert response.success and response.max_scale > 20.0  # T1-C7 only: ~45 N m
    request.variant = 'full'
    request.capped_groups = ['trapezius']
    request.group_caps = [0.0]
    capped = call(probe, ComputeMvc, '/neck/compute_mvc', request)
    assert capped.success and capped.max_scale < response.max_scale
    request.group_caps = []
    assert not call(probe, ComputeMvc, '/neck/compute_mvc', request).success


def test_loads_are_answered_during_a_slow_mvc_request(allocator_node, probe):
    """A stepping MVC sweep (seconds) does not hold up the loads published meanwhile."""
    probe.subscribe('/neck/muscle_activations', MuscleActivations, QOS)
    publisher = probe.node.create_publisher(WrenchStamped, '/neck/desired_head_load', QOS)
    probe.wait_for_subscribers(publisher)
    call(probe, ComputeMvc, '/neck/compute_mvc', ComputeMvc.Request())  # node is up
    client = probe.node.create_client(ComputeMvc, '/neck/compute_mvc')
    request = ComputeMvc.Request()
    request.direction.force.x = 1.0
    request.method = 'stepping'  # about 210 feasibility LPs
    future = client.call_async(request)
    time.sleep(0.3)  # the sweep is under way
    for _ in range(5):
        publisher.publish(_load(50.0))
    answers = probe.wait_for('/neck/muscle_activations', 5, timeout=30.0)
    answered_while_busy = not future.done()
    deadline = time.monotonic() + 60.0
    while not future.done() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert future.done() and future.result().success
    assert answered_while_busy, 'the loads waited for the MVC sweep'
    assert all(a.status == MuscleActivations.STATUS_OK for a in answers[:5])


def test_allocator_frames_and_parameter_ranges(allocator_node, probe):
    """Loads in t1 are converted, empty or unknown frames refused; ranges refuse values."""
    probe.subscribe('/neck/muscle_activations', MuscleActivations, QOS)
    publisher = probe.node.create_publisher(WrenchStamped, '/neck/desired_head_load', QOS)
    probe.wait_for_subscribers(publisher)
    call(probe, ComputeMvc, '/neck/compute_mvc', ComputeMvc.Request())  # node is up
    for msg in (_load(50.0, frame='t1'), _load(50.0, frame=''), _load(50.0, frame='map')):
        publisher.publish(msg)
    answers = probe.wait_for('/neck/muscle_activations', 3)
    assert answers[0].status == MuscleActivations.STATUS_OK
    assert [a.status for a in answers[1:]] == [MuscleActivations.STATUS_INVALID_INPUT] * 2
    assert "'map' is not one of head_cog, t1" in answers[2].status_message
    refused = _set(probe, 'tolerance', ParameterType.PARAMETER_DOUBLE, double_value=2.0)
    assert not refused.successful
    assert _set(probe, 'tolerance', ParameterType.PARAMETER_DOUBLE,
                double_value=0.02).successful


def test_keep_latest_answers_every_load_skipping_stale_ones(domain_id, processes, probe):
    """load_policy keep_latest: a burst of slow loads, each answered, the stale ones SKIPPED."""
    process = start_runner(['node', 'neck_muscle_allocator', 'allocator', '--name',
                            'neck_muscle_allocator', '--param', 'load_policy:=keep_latest'],
                           domain_id, name='allocator')
    processes.append(process)
    probe.subscribe('/neck/muscle_activations', MuscleActivations, QOS)
    publisher = probe.node.create_publisher(WrenchStamped, '/neck/desired_head_load', QOS)
    probe.wait_for_subscribers(publisher)
    call(probe, ComputeMvc, '/neck/compute_mvc', ComputeMvc.Request())  # node is up
    count = 60
    for k in range(count):  # 10x strength: each takes the strength LP (about 10-20 ms)
        msg = _load(2000.0 + k)
        msg.header.stamp.nanosec = k + 1
        publisher.publish(msg)
    answers = probe.wait_for('/neck/muscle_activations', count, timeout=60.0)
    statuses = [a.status for a in answers]
    assert len(answers) == count
    assert set(statuses) <= {MuscleActivations.STATUS_INFEASIBLE,
                             MuscleActivations.STATUS_SKIPPED}
    assert statuses.count(MuscleActivations.STATUS_SKIPPED) >= 1
    last = max(answers, key=lambda a: a.header.stamp.nanosec)
    assert last.header.stamp.nanosec == count
    assert last.status == MuscleActivations.STATUS_INFEASIBLE  # the newest is always solved
    assert sorted(a.header.stamp.nanosec for a in answers) == list(range(1, count + 1))
    process.stop()
    assert 'loads skipped (keep_latest)' in process.output


@pytest.mark.parametrize('argv, expected', [
    ([], ('neck_simulator', '/')),
    (['--ros-args', '-r', '__node:=sim2'], ('sim2', '/')),
    (['--ros-args', '--remap', '__ns:=/neck2'], ('neck_simulator', '/neck2')),
    (['--ros-args', '-r', 'neck_simulator:__node:=other', '-r', '__ns:=b'], ('other', '/b')),
    (['--ros-args', '-r', 'someone_else:__node:=x'], ('neck_simulator', '/')),
    (['-r', '__node:=not_a_ros_arg'], ('neck_simulator', '/')),
])
def test_the_remapped_name_a_node_checks_for(argv, expected):
    """The duplicate check looks for the name and namespace the remaps give the node."""
    from neck_sim.node_support import resolved_node_name
    assert resolved_node_name('neck_simulator', args=['simulator', *argv]) == expected


def test_loads_lost_on_the_way_are_reported(allocator_node, probe):
    """A sender whose history overwrites unacknowledged loads: the allocator says how many."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    shallow = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2,
                         reliability=ReliabilityPolicy.RELIABLE)
    probe.subscribe('/neck/muscle_activations', MuscleActivations, QOS)
    publisher = probe.node.create_publisher(WrenchStamped, '/neck/desired_head_load', shallow)
    probe.wait_for_subscribers(publisher)
    call(probe, ComputeMvc, '/neck/compute_mvc', ComputeMvc.Request())  # node is up
    for _ in range(3000):  # far faster than the allocator reads: the depth-2 history drops
        publisher.publish(_load(2000.0))
    match = allocator_node.wait_for_line(r'(\d+) loads lost before they reached the allocator')
    assert int(match.group(1)) > 0
    answered = len(probe.received.get('/neck/muscle_activations', []))
    assert answered < 3000  # the ones that did arrive are answered; the rest is reported


@pytest.mark.parametrize('override, reason', [
    ('static_model_file:=/nonexistent/model.npz',
     'static model file not found: /nonexistent/model.npz'),
    ('load_policy:=drop_everything', 'load_policy must be one of'),
])
def test_allocator_with_a_bad_configuration_says_so_in_one_line(domain_id, processes,
                                                                override, reason):
    """A missing model file or an unknown policy: one [FATAL] line, no traceback, exit 1."""
    process = start_runner(['node', 'neck_muscle_allocator', 'allocator', '--param', override],
                           domain_id, name='allocator')
    processes.append(process)
    assert process.process.wait(60) == 1
    process.stop()
    assert any('[FATAL]' in line and reason in line for line in process.output.splitlines()), \
        process.output
    assert 'Traceback' not in process.output, process.output
