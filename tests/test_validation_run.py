"""
A short bag-recorded validation run (config/protocols/ci_short.yaml), read back from the bag.

The whole graph runs as the README's main job does (simulator, allocator, validator with
the recorder, experiment runner). The test then checks, from the bag alone:
  * nothing was lost: for every topic the bag holds as many messages as its publishers sent;
  * every protocol step (four directions at 50 % MVC and extension at MVC) was compared and
    settled, and the validator's deviations agree with a recomputation from the raw
    /neck/head_wrench samples in the bag;
  * the deviation target (< 5 %) — a known failure of the current model, kept as a strict
    xfail so that it turns into a failure the day it passes (and the marker must go);
  * the in-process verification (neck_bringup.static_dynamic) gives the graph's deviations.
The main job runs both static models (atlas, then paper), one graph run and bag each.
"""

import json
import pathlib
import subprocess
import sys

from neck_bringup import bag_tools, main_job
from neck_bringup.testing import ros_environment, unique_domain_id
import numpy as np
import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
PROTOCOL = REPO / 'config' / 'protocols' / 'ci_short.yaml'
DIRECTIONS = {'flexion_50', 'extension_50', 'lateral_left_50', 'axial_rotation_right_50',
              'extension_100'}


MODELS = ('atlas', 'paper')  # the main job's default: this project's model, the paper's


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    """Run the main job on the short protocol once; return (exit code, output, bags, report)."""
    bag = tmp_path_factory.mktemp('validation') / 'bag'
    env = ros_environment(unique_domain_id())
    env['NECK_REPO'] = str(REPO)
    result = subprocess.run(
        [sys.executable, '-m', 'neck_bringup.main_job', '--protocol', str(PROTOCOL),
         '--bag', str(bag), '--timeout', '600'], cwd=REPO, env=env, capture_output=True,
        text=True, timeout=1200)
    bags = {model: pathlib.Path(f'{bag}_{model}') for model in MODELS}
    return result.returncode, result.stdout + result.stderr, bags, pathlib.Path(f'{bag}_report')


def test_run_completes_and_bag_is_complete(run):
    """Exit 0; for each static model, every topic's bag count equals its publishers' count."""
    code, output, bags, _ = run
    assert code == 0, output[-3000:]
    for model, bag in bags.items():
        rows = main_job.completeness(bag, [])
        topics = {row[0] for row in rows}
        assert {'/clock', '/neck/joint_states', '/neck/head_wrench',
                '/neck/muscle_activations', '/neck/desired_head_load',
                '/neck/steady_state_comparison'} <= topics, model
        assert all(row[3] for row in rows), (model, rows)


def test_summary_names_each_static_model_and_its_largest_deviation(run):
    """The summary report: one section per static model, 'Largest deviation: X %' on a line."""
    _, _, bags, report = run
    text = (report / 'report.md').read_text()
    assert 'Head fixture: vertical_free' in text
    for model, bag in bags.items():
        assert f'## Static model {model}' in text
        final = _final(bag)
        largest = max(row['relative_deviation'] for row in final.values()
                      if row['relative_deviation'] == row['relative_deviation'])  # not NaN
        assert f'Largest deviation: {100 * largest:.2f} %' in text
        own = (pathlib.Path(f'{bag}_report') / 'report.md').read_text()
        assert '| head fixture | vertical_free |' in own


def _final(bag):
    return main_job.final_per_label(main_job.comparisons(bag))


# Steps of this protocol known not to settle within the paper's 1 s, per static model, as
# the in-process verification measures them (python -m neck_bringup.static_dynamic
# --protocol config/protocols/ci_short.yaml --fixture vertical_free): the paper's 21-DOF
# model's lateral_left_50 (1.00 s, not settled; slowest relaxation 0.48 s, C2-C1 pitch: that
# model does not balance the atlas) since the C1-C0 centre moved to Chancey 2007's.
KNOWN_UNSETTLED = {'atlas': set(), 'paper': {'lateral_left_50'}}


def test_every_direction_compared_and_settled(run):
    """
    Each of the five steps compared, both models; settled within the paper's 1 s.

    Every step of this project's model settles; of the paper's model at most the known
    ones do not (an unsettled step is compared at the validator's 1 s limit, flagged).
    """
    for model, bag in run[2].items():
        final = _final(bag)
        assert DIRECTIONS <= set(final), model
        unsettled = {label for label in DIRECTIONS if not final[label]['settled']}
        assert unsettled <= KNOWN_UNSETTLED[model], (model, unsettled)
        for label in DIRECTIONS - unsettled:
            assert final[label]['settling_time'] <= 1.0, (model, label)


def test_deviations_agree_with_the_raw_wrench_in_the_bag(run):
    """Recompute each step's measured load from /neck/head_wrench samples (2 % of |static|)."""
    bag = run[2]['atlas']
    stamps, wrenches = [], []
    for _, _, msg in bag_tools.read_messages(bag, topics=['/neck/head_wrench']):
        stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
        w = msg.wrench
        wrenches.append([w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z])
    stamps, wrenches = np.array(stamps), np.array(wrenches)
    comparisons = [(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec, msg)
                   for _, _, msg in bag_tools.read_messages(
                       bag, topics=['/neck/steady_state_comparison'])]
    checked = 0
    for time, msg in comparisons:
        if msg.label not in DIRECTIONS:
            continue
        window = (stamps > time - 0.1 - 1e-6) & (stamps <= time + 1e-6)
        measured = wrenches[window].mean(axis=0)
        static = np.array([msg.static_model_load.force.x, msg.static_model_load.force.y,
                           msg.static_model_load.force.z, msg.static_model_load.torque.x,
                           msg.static_model_load.torque.y, msg.static_model_load.torque.z])
        requested = static / max(np.linalg.norm(static), 1e-12)
        expected = abs(requested @ (measured - static)) / abs(requested @ static)
        assert msg.relative_deviation == pytest.approx(expected, abs=0.02), msg.label
        checked += 1
    assert checked == len(DIRECTIONS)


@pytest.mark.xfail(strict=True, reason='known: the dynamic model deviates up to 14 % (atlas) '
                   'and 15 % (paper) from the static model on this protocol (issue note); the '
                   'target is < 5 %')
def test_deviation_target_five_percent(run):
    """The project's target: every direction within 5 % of the static model's load."""
    final = _final(run[2]['atlas'])
    assert max(final[label]['relative_deviation'] for label in DIRECTIONS) < 0.05


def test_environment_keeps_dds_local():
    """The run's environment confines DDS to this machine with a domain of its own."""
    env = ros_environment(123)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['ROS_DOMAIN_ID'] == '123'


# Largest gap per step allowed [fraction]: the 0.1 percentage point for both models.
# Measured with the experiment in lockstep running the simulator to each step's end exactly
# (~/run_until): at most 0.04 pp (atlas) and 0.01 pp (paper); before ~/run_until the graph
# applied each step's activations 40-50 ms of simulated time late (the experiment's pause
# reached a simulator running as fast as it can only then) and the gap was up to 0.17 pp.
IN_PROCESS_GAP = {'atlas': 0.001, 'paper': 0.001}


@pytest.mark.parametrize('model', MODELS)
def test_in_process_verification_reproduces_the_graph(run, model):
    """
    neck_bringup.static_dynamic on the same protocol and fixture gives the graph's deviations.

    Within 0.1 percentage point per step for both static models, so that the report in
    docs/verification is the validation graph's answer without ROS.
    """
    from neck_bringup import static_dynamic
    from neck_bringup.experiment import load_protocol
    from neck_muscle_allocator.static_model import STATIC_MODEL_FILES, StaticModel
    final = _final(run[2][model])
    fixture = main_job.graph_fixture(REPO / 'config' / 'validation_graph.yaml')
    results, _ = static_dynamic.run_protocol(load_protocol(str(PROTOCOL)),
                                             StaticModel.load(STATIC_MODEL_FILES[model]),
                                             fixture=fixture, progress=None)
    compared = 0
    for result in results:
        if result['label'] in DIRECTIONS:
            graph = final[result['label']]['relative_deviation']
            gap = abs(graph - result['figures']['relative_deviation'])
            assert gap < IN_PROCESS_GAP[model], (result['label'], graph, gap)
            compared += 1
    assert compared == len(DIRECTIONS)


@pytest.mark.parametrize('arguments, message', [
    (['--protocol', 'BAD_PROTOCOL'], "unknown direction 'flexon'"),
    (['--static-model', 'REORDERED'], 'changed after it was written'),
    (['--static-model', '/nonexistent/model.npz'], 'not found'),
])
def test_bad_inputs_are_refused_before_the_graph_starts(tmp_path, arguments, message):
    """A bad protocol or static model: exit 2 at once, the reason named, no bag left."""
    from neck_muscle_allocator.static_model import STATIC_MODEL_FILE
    protocol = tmp_path / 'bad.yaml'
    protocol.write_text('steps: [{label: a, direction: flexon}]\n')
    with np.load(STATIC_MODEL_FILE) as data:
        arrays = {k: data[k] for k in data.files}
    header = json.loads(str(arrays['header']))
    header['muscle_names'] = header['muscle_names'][::-1]
    arrays['header'] = np.array(json.dumps(header))
    reordered = tmp_path / 'reordered.npz'
    np.savez(reordered, **arrays)
    arguments = [{'BAD_PROTOCOL': str(protocol), 'REORDERED': str(reordered)}.get(a, a)
                 for a in arguments]
    bag = tmp_path / 'bag'
    result = subprocess.run([sys.executable, '-m', 'neck_bringup.main_job', '--bag', str(bag),
                             *arguments], capture_output=True, text=True, timeout=120,
                            env=ros_environment(unique_domain_id()))
    assert result.returncode == 2, result.stdout + result.stderr
    assert message in result.stderr
    assert not bag.exists()


def test_main_jobs_reserve_domains_of_their_own():
    """Two runs at once get different domains, outside the tests' and a shell's; loopback."""
    from neck_bringup.dds import MAIN_JOB_DOMAINS, reserve_domain
    first, held = reserve_domain()
    try:
        second, also_held = reserve_domain()
        try:
            assert first != second and {first, second} <= set(MAIN_JOB_DOMAINS)
            assert held.getsockname()[0] == '127.0.0.1'
        finally:
            also_held.close()
    finally:
        held.close()
    assert reserve_domain(range(first, first + 1))[0] == first  # free again once released


def test_publishers_counts_come_from_the_bag(tmp_path):
    """PublishedCounts in the bag: the last per node, a respawned node's earlier counts kept."""
    store = bag_tools.make_typestore()
    counts_type = store.types['neck_msgs/msg/PublishedCounts']
    time_type = store.types['builtin_interfaces/msg/Time']
    bag = tmp_path / 'bag'
    with bag_tools.BagWriter(bag) as writer:
        writer.add_topic('/neck/published_counts', 'neck_msgs/msg/PublishedCounts')
        for stamp, (node, clock, answers) in enumerate([
                ('/neck/neck_simulator', 10, 0), ('/neck/neck_muscle_allocator', 0, 5),
                ('/neck/neck_simulator', 20, 0), ('/neck/neck_muscle_allocator', 0, 7),
                ('/neck/neck_muscle_allocator', 0, 2)]):  # respawned: counts from 0 again
            topics = ['/clock'] if clock else ['/neck/muscle_activations']
            message = counts_type(time_type(stamp, 0), node, topics,
                                  np.array([clock or answers], dtype=np.uint64))
            writer.write('/neck/published_counts', message, stamp + 1)
    assert main_job.bag_published_counts(bag) == {'/clock': 20, '/neck/muscle_activations': 9}


def test_off_request_shows_what_the_along_request_figure_hides():
    """A twist met exactly along Mz but with 114.5 N of Fx: 114.5 N off the request."""
    force, moment = main_job.off_request([0, 0, 0, 0, 0, 14.8], [0, 0, 0, 0, 0, 14.8],
                                         [-114.5, 0, -1085.9, 0, -10.2, 14.3])
    assert force == pytest.approx(114.5) and moment == pytest.approx(10.2)
    assert main_job.off_request([208.1, 0, 0, 0, 0, 0], [208.1, 0, 0, 0, 0, 0],
                                [52.0, 0, -1222.5, 0, 0, 0]) == (0.0, 0.0)  # along only
