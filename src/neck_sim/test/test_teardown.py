"""Ending a node's process once its work is done, without rclpy's teardown."""

import subprocess
import sys

from neck_sim.node_support import exit_code_of

ENDING = """
import sys
from neck_sim.node_support import end_without_teardown
print('report printed', end='')  # unflushed: must still come out
sys.stderr.write('warning written')
end_without_teardown(3)
print('never reached')
"""


def test_the_process_ends_at_once_with_its_code_and_its_output():
    """end_without_teardown flushes what was printed and exits with the run's code."""
    done = subprocess.run([sys.executable, '-c', ENDING], capture_output=True, text=True,
                          timeout=30)
    assert done.returncode == 3
    assert done.stdout == 'report printed'
    assert 'warning written' in done.stderr


def test_exit_codes_follow_the_ending():
    """Normal end 0, SystemExit its code, any other error 1."""
    assert exit_code_of(None) == 0
    assert exit_code_of(SystemExit(2)) == 2
    assert exit_code_of(SystemExit(None)) == 0
    assert exit_code_of(SystemExit('message')) == 1
    assert exit_code_of(RuntimeError('x')) == 1
