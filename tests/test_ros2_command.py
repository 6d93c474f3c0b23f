"""
The workspace's `ros2` command, used as a ROS user would (ros2_ws/bin/ros2, only ros2 verbs).

One session: start the simulator and the allocator with `ros2 run` (parameters from the
config file by node name), look at the graph, echo, publish a load and see the answer, set
a parameter (and have a bad value refused), call services, record a bag, inspect and play it.
"""

import pathlib
import signal
import subprocess

from neck_bringup.testing import ManagedProcess, ros_environment
import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
ROS2 = str(REPO / 'ros2_ws' / 'bin' / 'ros2')


def ros2(domain_id, *arguments, timeout=60):
    """Run one `ros2 ...` command to completion; return (exit code, stdout + stderr)."""
    result = subprocess.run([ROS2, *arguments], env=ros_environment(domain_id),
                            capture_output=True, text=True, timeout=timeout)
    return result.returncode, result.stdout + result.stderr


@pytest.fixture
def graph(domain_id, processes):
    """Start the simulator and the allocator, each with `ros2 run` and the config file."""
    started = []
    overrides = {'simulator': ['-p', 'start_paused:=false', '-p', 'real_time_factor:=1.0'],
                 'allocator': ['-p', 'use_sim_time:=false']}
    for package, executable in (('neck_sim', 'simulator'),
                                ('neck_muscle_allocator', 'allocator')):
        process = ManagedProcess([ROS2, 'run', package, executable, '--ros-args',
                                  '--params-file', str(REPO / 'config' / 'validation.yaml'),
                                  *overrides[executable]],
                                 ros_environment(domain_id), executable)
        processes.append(process)
        started.append(process)
    started[0].wait_for_line(r'258 muscles')
    started[1].wait_for_line(r'static model')
    return started


def test_a_user_session(domain_id, graph, tmp_path):
    """Every verb the README shows, with the outputs a ROS user expects."""
    code, out = ros2(domain_id, 'node', 'list')
    assert code == 0 and '/neck/neck_simulator' in out, out
    assert '/neck/neck_muscle_allocator' in out, out
    code, out = ros2(domain_id, 'topic', 'list', '-t')
    assert '/clock [rosgraph_msgs/msg/Clock]' in out and '/neck/head_wrench' in out, out
    code, out = ros2(domain_id, 'topic', 'echo', '/neck/head_wrench', '--once')
    assert code == 0 and out.count('---') == 1 and 'frame_id: head_cog' in out, out
    code, out = ros2(domain_id, 'param', 'get', '/neck/neck_simulator', 'timestep')
    assert code == 0 and out.startswith('Double value is: 0.001'), out
    code, out = ros2(domain_id, 'param', 'set', '/neck/neck_simulator', 'real_time_factor', '2.0')
    assert code == 0 and 'Set parameter successful' in out, out
    code, out = ros2(domain_id, 'param', 'set', '/neck/neck_simulator', 'real_time_factor',
                     '1000.0')
    assert code == 1 and 'out of range' in out, out
    code, out = ros2(domain_id, 'param', 'describe', '/neck/neck_simulator', 'timestep')
    assert 'Min value: 1e-05' in out and 'Read only: true' in out, out
    code, out = ros2(domain_id, 'service', 'call', '/neck/compute_mvc',
                     'neck_msgs/srv/ComputeMvc', '{direction: {force: {x: -1.0}}}')
    assert code == 0 and 'response:' in out and 'success=True' in out, out
    # A load in, its answer out: echo waits for an answer while pub sends a load every
    # second for 6 s (echo needs up to 2.5 s to discover the graph first).
    echo = ManagedProcess([ROS2, 'topic', 'echo', '/neck/muscle_activations',
                           'neck_msgs/msg/MuscleActivations', '--once', '--field', 'status'],
                          ros_environment(domain_id), 'echo')
    try:
        code, out = ros2(domain_id, 'topic', 'pub', '-t', '6', '-r', '1', '-w', '5',
                         '/neck/desired_head_load', 'geometry_msgs/msg/WrenchStamped',
                         '{header: {frame_id: head_cog}, wrench: {force: {x: 20.0}}}')
        assert code == 0 and 'publishing #1' in out, out
        echo.wait_for_line(r'^0$')  # STATUS_OK
        assert echo.process.wait(timeout=30) == 0
    finally:
        echo.stop()
    code, out = ros2(domain_id, 'topic', 'pub', '--once', '/neck/desired_head_load',
                     'geometry_msgs/msg/WrenchStamped', '{wrench: {forse: {x: 1.0}}}')
    assert code == 1 and "no field 'forse'" in out, out
    # Record, inspect, play back.
    bag = tmp_path / 'session'
    recorder = ManagedProcess([ROS2, 'bag', 'record', '-o', str(bag), '/clock',
                               '/neck/head_wrench'], ros_environment(domain_id), 'record')
    recorder.wait_for_line(r'recording into')
    ros2(domain_id, 'topic', 'hz', '/neck/head_wrench', '--duration', '2')
    assert recorder.stop(signal.SIGINT) == 0, recorder.output
    code, out = ros2(domain_id, 'bag', 'info', str(bag))
    assert code == 0 and 'Topic: /neck/head_wrench' in out and 'Storage id:        sqlite3' in out
    code, out = ros2(domain_id, 'bag', 'play', str(bag), '-r', '4', '--topics',
                     '/neck/head_wrench')
    assert code == 0 and 'played' in out, out
    code, out = ros2(domain_id, 'bag', 'info', str(tmp_path / 'missing'))
    assert code == 1 and 'cannot open bag' in out


def test_help_on_every_verb():
    """--help works for the command and every verb (no graph needed)."""
    verbs = {'topic': ['list', 'info', 'echo', 'pub', 'hz'], 'node': ['list', 'info'],
             'param': ['list', 'get', 'set', 'describe', 'dump'],
             'service': ['list', 'call'], 'bag': ['info', 'play', 'record', 'reindex']}
    assert subprocess.run([ROS2, '--help'], capture_output=True).returncode == 0
    assert subprocess.run([ROS2, 'run', '--help'], capture_output=True).returncode == 0
    for command, names in verbs.items():
        for verb in names:
            result = subprocess.run([ROS2, command, verb, '--help'], capture_output=True,
                                    text=True)
            assert result.returncode == 0 and 'usage: ros2' in result.stdout, (command, verb)


def test_a_second_node_of_the_same_name_is_refused(domain_id, processes):
    """A second simulator in the domain exits 2 with a clear reason; the first runs on."""
    first = ManagedProcess([ROS2, 'run', 'neck_sim', 'simulator'], ros_environment(domain_id),
                           'first')
    processes.append(first)
    first.wait_for_line(r'258 muscles')
    second = ManagedProcess([ROS2, 'run', 'neck_sim', 'simulator'],
                            ros_environment(domain_id), 'second')
    processes.append(second)
    try:
        code = second.process.wait(timeout=60)
    except subprocess.TimeoutExpired:
        code = None
    assert code == 2, second.output
    assert 'a node named /neck/neck_simulator is already running' in second.output
    assert first.process.poll() is None
    code, out = ros2(domain_id, 'node', 'list')
    assert out.split().count('/neck/neck_simulator') == 1, out
    # Under another name it may run beside the first.
    renamed = ManagedProcess([ROS2, 'run', 'neck_sim', 'simulator', '--ros-args', '-r',
                              '__node:=neck_simulator_2', '-p', 'start_paused:=true'],
                             ros_environment(domain_id), 'renamed')
    processes.append(renamed)
    renamed.wait_for_line(r'258 muscles')
    assert renamed.process.poll() is None


def test_two_necks_in_two_namespaces(domain_id, processes):
    """Allocators in /neck and /neck2 side by side: each answers its own loads only."""
    import math
    for namespace in ('/neck', '/neck2'):
        allocator = ManagedProcess([ROS2, 'run', 'neck_muscle_allocator', 'allocator',
                                    '--ros-args', '-r', f'__ns:={namespace}'],
                                   ros_environment(domain_id), f'allocator{namespace}')
        processes.append(allocator)
        allocator.wait_for_line(r'listening on ' + namespace + '/desired_head_load')
    code, out = ros2(domain_id, 'node', 'list')
    assert '/neck/neck_muscle_allocator' in out and '/neck2/neck_muscle_allocator' in out, out
    echoes = {ns: ManagedProcess([ROS2, 'topic', 'echo', f'{ns}/muscle_activations',
                                  'neck_msgs/msg/MuscleActivations', '--field',
                                  'feasible_scale'], ros_environment(domain_id), f'echo{ns}')
              for ns in ('/neck', '/neck2')}
    processes.extend(echoes.values())
    # 10x beyond strength on /neck2 only: INFEASIBLE with a scale < 0.2 there, nothing on /neck.
    code, out = ros2(domain_id, 'topic', 'pub', '-t', '6', '-r', '1', '-w', '5',
                     '/neck2/desired_head_load', 'geometry_msgs/msg/WrenchStamped',
                     '{header: {frame_id: head_cog}, wrench: {force: {x: 2000.0}}}')
    assert code == 0, out
    line = echoes['/neck2'].wait_for_line(r'^(0\.\d+)$')
    assert 0.0 < float(line.group(1)) < 0.2 and not math.isnan(float(line.group(1)))
    for echo in echoes.values():
        echo.stop()
    assert not [x for x in echoes['/neck'].lines if x.strip() and x != '---'], \
        echoes['/neck'].output
