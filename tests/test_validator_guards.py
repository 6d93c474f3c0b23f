"""
The validator does not compare what does not come from the simulator.

A head wrench published by another node (here the test's probe) is flagged: the comparison
says who else publishes and does not pass, however well it agrees. Non-finite wrenches are
refused outright.
"""

import math
import sys

from geometry_msgs.msg import WrenchStamped
from neck_bringup.testing import ManagedProcess, ros_environment
from neck_msgs.msg import ExperimentStep, MuscleActivations, SteadyStateComparison
from neck_muscle_allocator.static_model import STATIC_MODEL_FILE, StaticModel
from neck_sim.node_support import LOSSLESS


def test_forged_head_wrench_is_flagged(domain_id, probe, processes, tmp_path):
    """Wrenches from a node that is not neck_simulator: the comparison fails with a note."""
    validator = ManagedProcess([sys.executable, '-c', 'from neck_bringup.validator_node '
                                'import main; main()', '--ros-args', '-p',
                                f'output:={tmp_path / "bag"}'],
                               ros_environment(domain_id), 'validator')
    processes.append(validator)
    validator.wait_for_line(r'recording into')
    probe.subscribe('/neck/steady_state_comparison', SteadyStateComparison, LOSSLESS)
    node = probe.node
    steps = node.create_publisher(ExperimentStep, '/neck/experiment_step', LOSSLESS)
    loads = node.create_publisher(WrenchStamped, '/neck/desired_head_load', LOSSLESS)
    answers = node.create_publisher(MuscleActivations, '/neck/muscle_activations', LOSSLESS)
    wrenches = node.create_publisher(WrenchStamped, '/neck/head_wrench', LOSSLESS)
    for publisher in (steps, loads, answers, wrenches):
        probe.wait_for_subscribers(publisher)
    # The validator looks at the wrench's publishers every 0.5 s and says so, again when the
    # set changes: DDS discovery can name a publisher's node a moment after the publisher
    # itself (_NODE_NAME_UNKNOWN_ until then), so wait for the line that names it.
    validator.wait_for_line(r'head_wrench has publishers other than the simulator: .*'
                            r'test_probe')
    names = StaticModel.load(STATIC_MODEL_FILE).muscle_names
    steps.publish(ExperimentStep(label='forged', index=1, count=1, hold=1.0))
    load = WrenchStamped()
    load.header.frame_id = 'head_cog'
    load.wrench.force.x = 50.0
    loads.publish(load)
    answer = MuscleActivations(name=list(names), activation=[0.1] * len(names),
                               force=[0.0] * len(names), status=MuscleActivations.STATUS_OK,
                               feasible_scale=1.0)
    answer.requested_head_load = load.wrench
    answers.publish(answer)
    for index in range(60):  # the requested load itself: it would pass if it were genuine
        wrench = WrenchStamped()
        wrench.header.stamp.nanosec = index * 10_000_000
        wrench.header.frame_id = 'head_cog'
        wrench.wrench.force.x = 50.0 if index < 59 else math.nan
        wrenches.publish(wrench)
    comparison = probe.wait_for('/neck/steady_state_comparison', 1)[0]
    assert not comparison.passed
    assert 'head wrench also published by' in comparison.note and 'test_probe' in comparison.note
    validator.wait_for_line(r'head wrench refused')  # the NaN one
