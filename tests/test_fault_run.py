"""
Faults and bad input in a bag-recorded run (config/protocols/faults.yaml).

The validation graph plays a protocol with a NaN load, a load five times the extension MVC,
activations of the wrong length and a burst of 1000 loads in one second; the test kills the
allocator with SIGKILL mid-run and the runner respawns it. Checked from the bag and the
nodes' reports: every node stays up, each case is visible in the bag, the validator marks the
gap, and nothing recorded is lost.
"""

import os
import pathlib
import re
import signal
import subprocess
import sys
import threading

from neck_bringup import bag_tools, main_job
from neck_bringup.testing import ros_environment, unique_domain_id
from neck_msgs.msg import MuscleActivations
import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
PROTOCOL = REPO / 'config' / 'protocols' / 'faults.yaml'
STARTED = re.compile(r'\[runner\] started neck_muscle_allocator \(pid (\d+)\)')


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    """Run the fault protocol, killing the allocator at the bad_activations step."""
    bag = tmp_path_factory.mktemp('faults') / 'bag'
    env = ros_environment(unique_domain_id())
    env['NECK_REPO'] = str(REPO)
    process = subprocess.Popen(
        [sys.executable, '-m', 'neck_bringup.main_job', '--protocol', str(PROTOCOL),
         '--bag', str(bag), '--timeout', '600', '--static-model', 'atlas'], cwd=REPO, env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)
    lines, killed = [], []
    timer = threading.Timer(800, process.kill)
    timer.start()
    allocator_pid = None
    for line in process.stdout:
        lines.append(line.rstrip('\n'))
        match = STARTED.search(line)
        if match:
            allocator_pid = int(match.group(1))
        if 'bad_activations' in line and '[experiment]' in line and not killed:
            os.killpg(allocator_pid, signal.SIGKILL)
            killed.append(allocator_pid)
    process.wait()
    timer.cancel()
    return process.returncode, lines, bag, killed


def test_run_completes_and_every_node_stays_up(run):
    """The protocol completes; the allocator was killed once and respawned."""
    code, lines, _, killed = run
    text = '\n'.join(lines)
    assert killed, text[-3000:]
    assert 'experiment: protocol complete' in text, text[-3000:]
    assert re.search(r'restarting neck_muscle_allocator|neck_muscle_allocator.*restart', text)
    for node in ('neck_simulator', 'validator'):
        assert f'{node} exited with code 0' in text, node
    assert 'neck_muscle_allocator exited with code 0' in text  # the respawned one


def test_nothing_recorded_is_lost(run):
    """Bag counts equal the publishers' own counts, read from the bag (killed allocator: >=)."""
    _, lines, bag, _ = run
    recorded = bag_tools.topic_counts(bag)
    sent = main_job.bag_published_counts(bag)  # bookkeeping over ROS, not log text
    assert set(sent) >= {'/clock', '/neck/joint_states', '/neck/head_wrench',
                         '/neck/desired_head_load', '/neck/steady_state_comparison'}, sent
    # The killed allocator reported up to its last periodic count (<= 1 s before the kill).
    for topic, count in sent.items():
        if topic == '/neck/muscle_activations':
            assert recorded.get(topic, 0) >= count
        else:
            assert recorded.get(topic, 0) == count, topic


def _messages(bag, topic):
    return [msg for _, _, msg in bag_tools.read_messages(bag, topics=[topic])]


def test_each_case_is_visible_in_the_bag(run):
    """NaN -> INVALID_INPUT; 5x MVC -> INFEASIBLE at 20 %; bad length refused; gap marked."""
    bag = run[2]
    answers = _messages(bag, '/neck/muscle_activations')
    invalid = [m for m in answers if m.status == MuscleActivations.STATUS_INVALID_INPUT]
    statuses = [(m.status, m.status_message[:40]) for m in answers]
    assert invalid and 'non-finite' in invalid[0].status_message, statuses
    infeasible = [m for m in answers if m.status == MuscleActivations.STATUS_INFEASIBLE]
    assert infeasible and infeasible[0].feasible_scale == pytest.approx(0.2, rel=2e-3)
    assert any(len(m.name) == 257 for m in answers)  # the injected bad message is recorded
    events = [m.data for m in _messages(bag, '/neck/sim_events')]
    assert any('activations refused' in e for e in events), events
    notes = [m.note for m in _messages(bag, '/neck/steady_state_comparison')]
    assert any(n.startswith('gap') for n in notes), notes


def test_burst_of_1000_loads_is_answered(run):
    """All 1000 burst loads are in the bag, and the allocator answered every one of them."""
    bag = run[2]
    loads = [m for m in _messages(bag, '/neck/desired_head_load')
             if abs(m.wrench.force.x - 40.0) < 1e-9 and abs(m.wrench.force.y - 10.0) < 1e-9]
    assert len(loads) == 1000
    answers = [m for m in _messages(bag, '/neck/muscle_activations')
               if abs(m.requested_head_load.force.x - 40.0) < 1e-9
               and m.status == MuscleActivations.STATUS_OK]
    assert len(answers) == 1000


def test_allocator_recovers_after_the_restart(run):
    """The step after the restart is answered and compared again."""
    final = main_job.final_per_label(main_job.comparisons(run[2]))
    assert 'recovered' in final and final['recovered']['settled']
    assert not final['recovered']['note'].startswith('gap')
