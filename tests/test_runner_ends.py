"""
The runner never leaves orphans: its nodes stop when its output breaks or when it is killed.

- `runner graph ... | head -n 3`: once head exits, the runner's writes fail; it stops its
  nodes and exits 1 (before: it exited, the nodes kept running).
- SIGKILL of the runner (no chance to forward anything): the nodes get SIGTERM from the
  kernel (parent-death signal) and exit.
"""

import os
import pathlib
import re
import signal
import subprocess
import sys
import time

from neck_bringup.testing import ros_environment, start_runner

REPO = pathlib.Path(__file__).resolve().parents[1]
GRAPH = str(REPO / 'config' / 'demo_graph.yaml')


def alive(pid):
    """Return True if process `pid` exists and is not a zombie."""
    try:
        state = pathlib.Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return False
    return state != 'Z'


def wait_gone(pids, timeout=15.0):
    """Wait until none of `pids` is alive; return those still alive."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and any(alive(p) for p in pids):
        time.sleep(0.05)
    return [p for p in pids if alive(p)]


def test_broken_output_stops_the_graph(domain_id, tmp_path):
    """The reader of the runner's output goes away: the nodes stop, the runner exits 1."""
    log = tmp_path / 'pids.txt'
    env = ros_environment(domain_id)
    # head keeps 3 lines; tee writes every line to a file first, so the pids are known.
    shell = (f'{sys.executable} -m neck_bringup.runner graph {GRAPH}; echo "rc=$?" >> {log}.rc')
    pipeline = subprocess.Popen(['bash', '-c', f'({shell}) | tee {log} | head -n 4'],
                                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)
    try:
        pipeline.wait(timeout=60)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not pathlib.Path(f'{log}.rc').exists():
            time.sleep(0.1)
        pids = [int(p) for p in re.findall(r'\(pid (\d+)\)', log.read_text())]
        assert pids, log.read_text()
        assert wait_gone(pids) == [], 'nodes left running after the output broke'
        assert pathlib.Path(f'{log}.rc').read_text().strip() == 'rc=1'
    finally:
        try:
            os.killpg(pipeline.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def test_killed_runner_takes_its_nodes_along(domain_id, processes):
    """SIGKILL of the runner: every node it started exits within seconds."""
    runner = start_runner(['graph', GRAPH], domain_id)
    processes.append(runner)
    runner.wait_for_line(r'started listener \(pid \d+\)')
    pids = [int(p) for p in re.findall(r'\(pid (\d+)\)', runner.output)]
    runner.process.send_signal(signal.SIGKILL)
    runner.process.wait(timeout=10)
    assert wait_gone(pids) == [], 'nodes left running after the runner was killed'
