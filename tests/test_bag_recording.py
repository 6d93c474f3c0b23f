"""
Recording loses nothing: N messages on several topics give exactly N in the bag.

The recorder is stopped with SIGINT or SIGTERM while the graph is still up (mid-run); it
drains what it received and closes the bag, which must stay readable. A second case stops it
while messages are still being published: the bag then holds exactly what the recorder
reports, as an unbroken prefix of the sequence.
"""

import json
import signal
import sys

from geometry_msgs.msg import WrenchStamped
from neck_bringup import bag_tools
from neck_bringup.testing import ManagedProcess, ros_environment
from neck_msgs.msg import MuscleActivations
import pytest
from rclpy.duration import Duration
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

TOPICS = {
    '/neck/muscle_activations': (MuscleActivations, 'neck_msgs/msg/MuscleActivations'),
    '/neck/head_wrench': (WrenchStamped, 'geometry_msgs/msg/WrenchStamped'),
    '/joint_states': (JointState, 'sensor_msgs/msg/JointState'),
}
QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
# For the stream that outlives the recorder: a deep writer history never blocks publish().
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20000,
                        reliability=ReliabilityPolicy.RELIABLE)


def make_message(cls, sequence):
    """Return a message of `cls` carrying `sequence` in header.frame_id and a payload."""
    msg = cls()
    msg.header.frame_id = str(sequence)
    msg.header.stamp.sec = sequence
    if cls is MuscleActivations:
        msg.name = [f'segment_{i:03d}' for i in range(258)]
        msg.activation = [sequence * 1e-3] * 258
        msg.force = [1.0] * 258
    elif cls is JointState:
        msg.name = [f'joint_{i}' for i in range(48)]
        msg.position = [float(sequence)] * 48
    else:
        msg.wrench.force.x = float(sequence)
    return msg


def start_recorder(domain_id, bag_path, storage):
    """Start the recorder node directly (it is a console script of neck_bringup)."""
    topics = [f'{name}:{info[1]}' for name, info in TOPICS.items()]
    argv = [sys.executable, '-m', 'neck_bringup.recorder_node', '--ros-args',
            '-p', f'output:={bag_path}', '-p', f'storage:={storage}',
            '-p', 'topics:=[' + ','.join(f'"{t}"' for t in topics) + ']']
    return ManagedProcess(argv, ros_environment(domain_id), 'recorder')


def publishers_for(probe, qos=QOS):
    """One reliable publisher per topic."""
    return {name: probe.node.create_publisher(info[0], name, qos)
            for name, info in TOPICS.items()}


def wait_until_recording(probe, topics, timeout=30.0):
    """
    Block until the recorder reports a matched publisher on every topic of `topics`.

    A publisher's own match (wait_for_subscribers) can come before the recorder's reader has
    matched it: data sent in between reaches the reader only once it has, and a recorder
    stopped at once may record none of it (seen once in CI: 0 of 300 per topic).
    """
    import time
    from neck_msgs.msg import RecorderStatus
    probe.subscribe('/neck/recorder_status', RecorderStatus)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        statuses = probe.received.get('/neck/recorder_status', [])
        if statuses:
            matched = dict(zip(statuses[-1].topics, statuses[-1].matched_publishers))
            if all(matched.get(topic, 0) >= 1 for topic in topics):
                return
        time.sleep(0.02)
    raise TimeoutError(f'the recorder matched no publisher of {topics} within {timeout} s')


def recorded_counts(recorder):
    """Parse the recorder's closing report."""
    match = recorder.wait_for_line(r'recorder: recorded (\{.*\})')
    return json.loads(match.group(1))


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
@pytest.mark.parametrize('stop_signal', [signal.SIGINT, signal.SIGTERM])
def test_every_message_is_in_the_bag(domain_id, probe, tmp_path, storage, stop_signal):
    """N messages per topic, recorder stopped by a signal afterwards: exactly N in the bag."""
    count = 200
    bag_path = tmp_path / 'bag'
    recorder = start_recorder(domain_id, bag_path, storage)
    publishers = publishers_for(probe)
    for publisher in publishers.values():
        probe.wait_for_subscribers(publisher)
    for sequence in range(count):
        for name, publisher in publishers.items():
            publisher.publish(make_message(TOPICS[name][0], sequence))
    for publisher in publishers.values():
        assert publisher.wait_for_all_acked(timeout=Duration(seconds=30))
    code = recorder.stop(stop_signal)
    assert code == 0, recorder.output
    assert recorded_counts(recorder) == {name: count for name in TOPICS}
    assert bag_tools.topic_counts(bag_path) == {name: count for name in TOPICS}
    arrays = bag_tools.bag_to_arrays(bag_path)
    assert arrays['/neck/head_wrench']['wrench.force.x'].tolist() == list(range(count))
    assert arrays['/neck/muscle_activations']['activation'].shape == (count, 258)
    assert arrays['/joint_states']['position'].shape == (count, 48)


@pytest.mark.parametrize('stop_signal', [signal.SIGINT, signal.SIGTERM])
def test_stop_while_publishing_keeps_an_unbroken_prefix(domain_id, probe, tmp_path,
                                                        stop_signal):
    """Stopped mid-stream: the bag opens, matches the recorder's count, no gap in sequence."""
    bag_path = tmp_path / 'bag'
    recorder = start_recorder(domain_id, bag_path, 'sqlite3')
    publishers = publishers_for(probe, STREAM_QOS)
    for publisher in publishers.values():
        probe.wait_for_subscribers(publisher)
    wait_until_recording(probe, TOPICS)
    sequence = 0
    while sequence < 20000:
        for name, publisher in publishers.items():
            publisher.publish(make_message(TOPICS[name][0], sequence))
        sequence += 1
        if sequence == 300:
            recorder.signal_only_leader(stop_signal)
        if sequence > 300 and recorder.process.poll() is not None:
            break
    assert recorder.stop(stop_signal) == 0, recorder.output
    reported = recorded_counts(recorder)
    in_bag = bag_tools.topic_counts(bag_path)
    assert in_bag == reported
    assert all(n >= 300 for n in in_bag.values()), in_bag
    sequences = {}
    for topic, _timestamp, message in bag_tools.read_messages(bag_path):
        sequences.setdefault(topic, []).append(int(message.header.frame_id))
    for topic, values in sequences.items():
        assert values == list(range(len(values))), f'gap in {topic}'


def test_messages_a_publisher_overwrote_are_counted_as_missed(domain_id, probe, tmp_path):
    """
    A publisher whose shallow history overwrites what the recorder has not taken yet.

    The recorder is held (SIGSTOP) while 200 messages go to a depth-2 history, so that most
    of them are overwritten before it can take them: they are not in the bag, and the
    recorder says so, its count of missed messages plus the ones it recorded being exactly
    what was published.
    """
    import os
    import time
    count = 201
    shallow = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2,
                         reliability=ReliabilityPolicy.RELIABLE)
    name = '/neck/muscle_activations'
    bag_path = tmp_path / 'bag'
    recorder = start_recorder(domain_id, bag_path, 'sqlite3')
    publisher = probe.node.create_publisher(MuscleActivations, name, shallow)
    probe.wait_for_subscribers(publisher)
    # The first message acknowledged before the others: gaps are counted between received
    # messages, so one overwritten before the recorder's first arrival could not be seen.
    publisher.publish(make_message(MuscleActivations, 0))
    assert publisher.wait_for_all_acked(timeout=Duration(seconds=30))
    os.kill(recorder.process.pid, signal.SIGSTOP)
    try:
        for sequence in range(1, count):
            publisher.publish(make_message(MuscleActivations, sequence))
        time.sleep(0.2)
    finally:
        os.kill(recorder.process.pid, signal.SIGCONT)
    assert publisher.wait_for_all_acked(timeout=Duration(seconds=30))  # the last one is in
    assert recorder.stop(signal.SIGINT) == 0, recorder.output
    recorded = recorded_counts(recorder)[name]
    match = recorder.wait_for_line(r'recorder: missed (\{.*?\})')
    missed = json.loads(match.group(1))[name]
    assert missed > 100  # the held recorder took at most the history's depth and a few
    assert bag_tools.topic_counts(bag_path)[name] == recorded
    assert recorded + missed == count
    assert 'never delivered, not in the bag' in recorder.output  # warned when it happened


def test_corrupt_or_missing_bag_gives_clear_error(tmp_path):
    """Reading a bag that does not exist, or is garbage, raises BagError naming the path."""
    with pytest.raises(bag_tools.BagError, match='cannot open bag'):
        bag_tools.topic_counts(tmp_path / 'missing')
    broken = tmp_path / 'broken'
    broken.mkdir()
    (broken / 'metadata.yaml').write_text('not: [valid')
    with pytest.raises(bag_tools.BagError, match=str(broken)):
        list(bag_tools.read_messages(broken))
