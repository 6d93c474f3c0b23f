"""Two processes started by the runner exchange neck_msgs/MuscleActivations with 258 entries."""

import os
import pathlib
import re
import signal
import time

from neck_bringup.testing import start_runner
from neck_msgs.msg import MuscleActivations
import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]


GRAPH = str(REPO / 'config' / 'demo_graph.yaml')


@pytest.mark.parametrize('stop_signal', [signal.SIGINT, signal.SIGTERM])
def test_talker_listener_exchange_and_clean_stop(domain_id, probe, processes, stop_signal):
    """The listener accepts 258-segment messages; the runner stops both nodes, exit 0."""
    probe.subscribe('/neck/muscle_activations', MuscleActivations)
    runner = start_runner(['graph', GRAPH], domain_id)
    processes.append(runner)
    messages = probe.wait_for('/neck/muscle_activations', count=5)
    assert all(len(m.name) == 258 == len(m.activation) == len(m.force) for m in messages)
    runner.wait_for_line(r'\[listener\].*accepted 1 messages \(258 segments each\)')
    runner.signal_only_leader(stop_signal)
    code = runner.process.wait(60)
    runner.stop()
    output = runner.output
    assert code == 0, output
    assert 'talker exited with code 0' in output, output
    assert 'listener exited with code 0' in output, output
    assert 'demo_listener: accepted' in output and ' refused 0' in output, output


def test_bad_messages_are_refused_with_reason(domain_id, processes):
    """NaN and mismatched array lengths are logged and dropped by the receiving code path."""
    bad = start_runner(['graph', str(REPO / 'tests' / 'data' / 'demo_bad_graph.yaml')],
                       domain_id)
    processes.append(bad)
    bad.wait_for_line(r'refused MuscleActivations: activation: non-finite value nan at index 3')
    bad.wait_for_line(r'refused MuscleActivations: array lengths differ: 258 names, 257 forces')
    bad.wait_for_line(r'\[listener\].*accepted 1 messages')
    assert bad.stop() == 0, bad.output


def test_runner_unknown_node_and_missing_config(domain_id):
    """The runner exits 2 with a clear message for an unknown node or a missing file."""
    unknown = start_runner(['node', 'neck_bringup', 'no_such_node'], domain_id)
    assert unknown.process.wait(60) == 2
    unknown.stop()
    assert "no executable 'no_such_node' in package 'neck_bringup'" in unknown.output
    missing_pkg = start_runner(['node', 'no_such_package', 'x'], domain_id)
    assert missing_pkg.process.wait(60) == 2
    missing_pkg.stop()
    assert "package 'no_such_package' not found" in missing_pkg.output
    missing = start_runner(['graph', str(REPO / 'config' / 'does_not_exist.yaml')], domain_id)
    assert missing.process.wait(60) == 2
    missing.stop()
    assert 'graph file not found' in missing.output
    params = start_runner(['node', 'neck_bringup', 'demo_talker', '--params', 'nope.yaml'],
                          domain_id)
    assert params.process.wait(60) == 2
    params.stop()
    assert 'parameter file not found' in params.output


def test_runner_reports_a_node_that_died(domain_id, tmp_path, processes):
    """A required node that dies ends the graph; the runner names it and exits 1."""
    graph = tmp_path / 'graph.yaml'
    params = tmp_path / 'params.yaml'
    # A negative rate makes the talker raise at start-up: a real crash, not a simulated one.
    params.write_text('/**/talker:\n  ros__parameters:\n    rate: -1.0\n')
    graph.write_text('nodes:\n'
                     '  - {name: talker, package: neck_bringup, executable: demo_talker,\n'
                     '     parameters: [params.yaml]}\n'
                     '  - {name: listener, package: neck_bringup, executable: demo_listener}\n')
    runner = start_runner(['graph', str(graph)], domain_id)
    processes.append(runner)
    assert runner.process.wait(60) == 1
    runner.stop()
    assert "node 'talker' died unexpectedly" in runner.output
    assert 'failed node(s): talker' in runner.output
    assert 'listener exited with code 0' in runner.output


def test_launch_plan_is_the_runner_graph():
    """ros2 launch and the runner read the same graph file with the same semantics."""
    from neck_bringup.launch_graph import launch_plan
    from neck_bringup.runner import load_graph
    graph = REPO / 'config' / 'validation_graph.yaml'
    plan = launch_plan(graph, {'experiment': {'protocol_file': '/p.yaml'}})
    specs = load_graph(graph)
    assert [e['name'] for e in plan] == [s.name for s in specs] == [
        'neck_simulator', 'neck_muscle_allocator', 'validator', 'experiment']
    by_name = {e['name']: e for e in plan}
    assert by_name['experiment']['shutdown_on_exit']  # the run ends with the experiment
    assert by_name['neck_muscle_allocator']['respawn']
    assert not by_name['neck_muscle_allocator']['shutdown_on_exit']
    assert by_name['neck_simulator']['shutdown_on_exit']  # required: its death ends the run
    assert by_name['experiment']['parameters'][-1] == {'protocol_file': '/p.yaml'}
    for entry, spec in zip(plan, specs):
        assert entry['parameters'][:len(spec.parameters)] == spec.parameters
        assert all(pathlib.Path(p).is_file() for p in spec.parameters)


def test_cpu_placements_resolve_against_the_available_cpus():
    """`last` and `rest` split the CPUs; bad placements are refused with the reason."""
    from neck_bringup.runner import resolve_cpus, RunnerError
    assert resolve_cpus(None) is None
    assert resolve_cpus('last', {0, 1, 2, 3}) == (3,)
    assert resolve_cpus('rest', {0, 1, 2, 3}) == (0, 1, 2)
    assert resolve_cpus('last', {5}) == resolve_cpus('rest', {5}) == (5,)  # one CPU: both
    assert resolve_cpus('2,0', {0, 1, 2}) == resolve_cpus([0, 2], {0, 1, 2}) == (0, 2)
    for bad, reason in (('7', 'CPU 7 is not available here'), ('first', "'first' is not a"),
                        ([], 'expected last or rest'), ('', "'' is not a CPU number")):
        with pytest.raises(RunnerError, match=reason):
            resolve_cpus(bad, {0, 1})


def test_graph_file_cpu_placement_is_checked_and_reaches_launch(tmp_path):
    """A graph's `cpus:` is validated per node and becomes ros2 launch's taskset prefix."""
    from neck_bringup.launch_graph import launch_plan
    from neck_bringup.runner import load_graph, RunnerError
    graph = tmp_path / 'graph.yaml'
    graph.write_text('nodes:\n  - {name: a, package: neck_bringup, executable: demo_talker,'
                     ' cpus: [0, 99999]}\n')
    with pytest.raises(RunnerError, match=r'nodes\[0\]: cpus: CPU 99999 is not available'):
        load_graph(graph)
    available = sorted(os.sched_getaffinity(0))
    plan = {e['name']: e for e in launch_plan(REPO / 'config' / 'realtime_graph.yaml')}
    assert plan['neck_simulator']['prefix'] == f'taskset -c {available[-1]}'
    rest = ','.join(map(str, available[:-1] or available))
    assert plan['neck_muscle_allocator']['prefix'] == f'taskset -c {rest}'
    # The validation graph runs its simulator as fast as it can: not placed.
    validation = launch_plan(REPO / 'config' / 'validation_graph.yaml')
    assert all(entry['prefix'] is None for entry in validation)


def _allowed_cpus(pid):
    """Return {thread id: Cpus_allowed_list} of every thread of process `pid` (Linux)."""
    allowed = {}
    for task in pathlib.Path(f'/proc/{pid}/task').iterdir():
        for line in (task / 'status').read_text().splitlines():
            if line.startswith('Cpus_allowed_list:'):
                allowed[task.name] = line.split(':', 1)[1].strip()
    return allowed


def test_a_node_started_with_a_cpu_placement_runs_every_thread_there(domain_id, processes):
    """`--cpus last`: the node's process and all its threads (DDS ones too) stay on it."""
    last = max(os.sched_getaffinity(0))
    runner = start_runner(['node', 'neck_bringup', 'demo_listener', '--cpus', 'last'],
                          domain_id)
    processes.append(runner)
    runner.wait_for_line(rf'started demo_listener \(pid (\d+)\) on CPUs {last}')
    pid = int(re.search(r'started demo_listener \(pid (\d+)', runner.output).group(1))
    deadline = time.monotonic() + 30.0
    while len(_allowed_cpus(pid)) < 4 and time.monotonic() < deadline:
        time.sleep(0.1)  # until the node's DDS participant has started its threads
    time.sleep(0.5)
    allowed = _allowed_cpus(pid)
    assert len(allowed) >= 4, allowed
    assert set(allowed.values()) == {str(last)}, allowed
    assert runner.stop() == 0, runner.output


def test_realtime_graph_answers_a_load_with_its_nodes_placed(domain_id, probe, processes):
    """config/realtime_graph.yaml: the simulator on the last CPU, a load answered OK."""
    from geometry_msgs.msg import WrenchStamped
    from rosgraph_msgs.msg import Clock
    runner = start_runner(['graph', str(REPO / 'config' / 'realtime_graph.yaml')], domain_id)
    processes.append(runner)
    available = sorted(os.sched_getaffinity(0))
    rest = ','.join(map(str, available[:-1] or available))
    runner.wait_for_line(rf'started neck_simulator \(pid \d+\) on CPUs {available[-1]}')
    runner.wait_for_line(rf'started neck_muscle_allocator \(pid \d+\) on CPUs {rest}')
    runner.wait_for_line(r'listening on /neck/desired_head_load', timeout=60.0)
    probe.subscribe('/neck/muscle_activations', MuscleActivations)
    probe.subscribe('/clock', Clock)
    probe.wait_for('/clock', 10)  # the simulator runs (real time, not paused)
    publisher = probe.node.create_publisher(WrenchStamped, '/neck/desired_head_load', 10)
    probe.wait_for_subscribers(publisher)
    load = WrenchStamped()
    load.header.frame_id = 'head_cog'
    load.wrench.force.x = 30.0
    publisher.publish(load)
    answer = probe.wait_for('/neck/muscle_activations', 1)[-1]
    assert answer.status == MuscleActivations.STATUS_OK, answer.status_message
    assert len(answer.name) == len(answer.activation) == 258
    assert runner.stop() == 0, runner.output
