"""The teardown watchdog: a process whose work is done cannot hang in the DDS teardown."""

import subprocess
import sys
import time

from neck_sim.node_support import exit_code_of

HANGING = """
import time
from neck_sim.node_support import exit_if_teardown_hangs
exit_if_teardown_hangs(3, limit=0.3)
time.sleep(60)  # a teardown that never returns
"""


def test_a_hanging_teardown_ends_with_the_runs_exit_code():
    """The watchdog ends a process stuck after its work with the code it would have had."""
    start = time.monotonic()
    done = subprocess.run([sys.executable, '-c', HANGING], capture_output=True, text=True,
                          timeout=30)
    assert done.returncode == 3, done.stderr
    assert time.monotonic() - start < 20
    assert 'teardown took over 0.3 s' in done.stderr


def test_exit_codes_follow_the_ending():
    """Normal end 0, SystemExit its code, any other error 1."""
    assert exit_code_of(None) == 0
    assert exit_code_of(SystemExit(2)) == 2
    assert exit_code_of(SystemExit(None)) == 0
    assert exit_code_of(SystemExit('message')) == 1
    assert exit_code_of(RuntimeError('x')) == 1
