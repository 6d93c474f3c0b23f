"""
Crash-safe bags: a killed writer loses at most its last flush period, a full disk is caught.

- SIGKILL while writing (sqlite3 and MCAP): the bag left behind has a current
  metadata.yaml; `bag_tools repair` makes it readable with every message up to the last
  flush, as an unbroken sequence, and the loss is at most one second of messages.
- A full disk (a 1 MiB tmpfs in a user and mount namespace): the writer sees BagError
  naming the disk at once, and the durable part stays readable after repair.
- The recorder node killed with SIGKILL mid-run: the same, through the node.
"""

import os
import pathlib
import re
import shutil
import signal
import subprocess
import sys
import time

from geometry_msgs.msg import WrenchStamped
from neck_bringup import bag_tools
from neck_bringup.testing import ManagedProcess, ros_environment
import pytest
from rclpy.duration import Duration
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

WORKER = pathlib.Path(__file__).resolve().parent / 'bag_writer_worker.py'
TOPIC = '/neck/head_wrench'


def sequence_numbers(bag):
    """Return the force.x sequence numbers of the bag's messages, as ints, in order."""
    arrays = bag_tools.bag_to_arrays(bag, [TOPIC])
    return arrays[TOPIC]['wrench.force.x'].astype(int).tolist() if TOPIC in arrays else []


def env_with_path():
    """Return the environment with this import path (the worker imports the bag tools)."""
    return dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path), PYTHONUNBUFFERED='1')


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_killed_writer_loses_at_most_the_last_flush(tmp_path, storage):
    """SIGKILL after about 1.5 s of writing: repair recovers an unbroken prefix."""
    bag = tmp_path / 'bag'
    worker = ManagedProcess([sys.executable, str(WORKER), str(bag), storage], env_with_path(),
                            'writer')
    worker.wait_for_line(r'written 1000\b')
    written = int(re.findall(r'written (\d+)', worker.output)[-1])
    worker.process.send_signal(signal.SIGKILL)
    worker.process.wait(timeout=10)
    assert (bag / 'metadata.yaml').is_file()
    counts = bag_tools.repair(bag)
    recovered = sequence_numbers(bag)
    assert counts == {TOPIC: len(recovered)}
    assert recovered == list(range(len(recovered))), 'gap in the recovered messages'
    # At about 1 message/ms, one second is <= 1000 messages; the flush period is 0.2 s.
    assert len(recovered) >= written - 1000, (len(recovered), written)
    assert bag_tools.topic_counts(bag) == {TOPIC: len(recovered)}


def test_repair_refuses_what_is_not_a_bag(tmp_path):
    """A folder without a bag file, and a file that is not MCAP, get a reason."""
    with pytest.raises(bag_tools.BagError, match='no .db3 or .mcap'):
        bag_tools.repair(tmp_path)
    (tmp_path / 'x.mcap').write_bytes(b'not an mcap file')
    with pytest.raises(bag_tools.BagError, match='bad magic'):
        bag_tools.repair(tmp_path)


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_full_disk_is_reported_and_the_durable_part_kept(tmp_path, storage):
    """A 1 MiB filesystem fills up: BagError says so, repair gives back the durable part."""
    unshare = shutil.which('unshare')
    if unshare is None:
        pytest.skip('unshare (util-linux) not installed')
    mount_point = tmp_path / 'small'
    mount_point.mkdir()
    script = (f'mount -t tmpfs -o size=1M tmpfs {mount_point} && '
              f'{sys.executable} {WORKER} {mount_point}/bag {storage} 200; code=$?; '
              f'cp -r {mount_point}/bag {tmp_path}/copy; exit $code')
    result = subprocess.run([unshare, '--user', '--map-root-user', '--mount', 'sh', '-c',
                             script], env=env_with_path(), capture_output=True, text=True,
                            timeout=120)
    if 'mount' in result.stderr and result.returncode not in (0, 3):
        pytest.skip(f'cannot mount a tmpfs here: {result.stderr.strip()}')
    assert result.returncode == 3, result.stdout + result.stderr
    assert re.search(r'error: bag .*disk full', result.stdout), result.stdout
    copy = tmp_path / 'copy'
    counts = bag_tools.repair(copy)
    recovered = sequence_numbers(copy)
    assert counts == {TOPIC: len(recovered)} and len(recovered) > 100, counts
    assert recovered == list(range(len(recovered)))


def test_recorder_node_killed_mid_run(domain_id, probe, tmp_path):
    """The recorder SIGKILLed while recording: repair recovers what it flushed."""
    bag = tmp_path / 'bag'
    argv = [sys.executable, '-m', 'neck_bringup.recorder_node', '--ros-args',
            '-p', f'output:={bag}', '-p', 'flush_period:=0.2',
            '-p', f'topics:=["{TOPIC}:geometry_msgs/msg/WrenchStamped"]']
    recorder = ManagedProcess(argv, ros_environment(domain_id), 'recorder')
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,
                     reliability=ReliabilityPolicy.RELIABLE)
    publisher = probe.node.create_publisher(WrenchStamped, TOPIC, qos)
    probe.wait_for_subscribers(publisher)
    for sequence in range(3000):
        message = WrenchStamped()
        message.wrench.force.x = float(sequence)
        publisher.publish(message)
    assert publisher.wait_for_all_acked(timeout=Duration(seconds=30))
    # Everything was delivered; wait for one flush period and a margin, then kill.
    time.sleep(1.0)
    recorder.process.send_signal(signal.SIGKILL)
    recorder.process.wait(timeout=10)
    bag_tools.repair(bag)
    recovered = sequence_numbers(bag)
    assert recovered == list(range(3000))
    # The offered QoS is in the metadata (discovery carries reliability and durability; the
    # history depth is not announced by DDS, as in `ros2 bag record`).
    metadata = (bag / 'metadata.yaml').read_text()
    assert 'reliability: reliable' in metadata and 'durability: volatile' in metadata, metadata
