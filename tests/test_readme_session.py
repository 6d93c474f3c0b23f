"""
The README's "Using the workspace" commands, run literally and in order, as a user would.

Each line of the README block is one shell command, run from a folder that holds the
repository's config/ and ros2_ws/ (so bags/ lands in the test's folder) after `source
ros2_ws/env.sh`, as the block's first line says. Commands marked "runs until Ctrl-C" are
started in the background: `ros2 run` until it is up, `ros2 bag record` for a few seconds
and then stopped with SIGINT before the next command; everything still running is stopped
with SIGINT before the last line, which runs the whole validation graph alone.
"""

import os
import pathlib
import re
import signal
import subprocess
import time

from neck_bringup.testing import ManagedProcess, ros_environment
import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
LONG_RUNNING = 'runs until Ctrl-C'
READY = {'neck_sim simulator': r'258 muscles', 'allocator allocator': r'listening on',
         'bag record': r'recording into'}


def readme_commands():
    """Return [(command, runs_until_stopped)] of the README's "Using the workspace" block."""
    text = (REPO / 'README.md').read_text()
    section = text.split('## Using the workspace', 1)[1]
    block = []
    for line in section.splitlines()[1:]:
        if line.startswith('    '):
            block.append(line[4:])
        elif block and not line.strip():
            break
    commands, current = [], ''
    for line in block:
        current += line.rstrip('\\').rstrip() + ' ' if line.endswith('\\') else line
        if not line.endswith('\\'):
            long_running = LONG_RUNNING in current or 'until Ctrl-C' in current
            command = re.sub(r'\s+#[^"]*$', '', current).strip()
            commands.append((command, long_running))
            current = ''
    return commands


def test_the_readme_block_is_what_this_test_expects():
    """The parser sees the block: the env line first, the graph line last."""
    commands = readme_commands()
    assert commands[0][0] == 'source ros2_ws/env.sh'
    assert commands[-1][0].startswith('ros2_ws/neck-run graph')
    assert sum(1 for _, long_running in commands if long_running) == 4, commands


def test_readme_session(domain_id, tmp_path, processes):
    """Every command exits 0 (or, if long-running, starts and stops cleanly)."""
    for name in ('config', 'ros2_ws', 'README.md'):
        os.symlink(REPO / name, tmp_path / name)
    env = ros_environment(domain_id)
    env.pop('NECK_REPO', None)  # as in a fresh shell: env.sh sets it
    commands = readme_commands()
    assert commands[0][0] == 'source ros2_ws/env.sh'
    background = []
    outputs = {}
    for command, long_running in commands[1:]:
        shell = f'source ros2_ws/env.sh >/dev/null && exec {command}'
        if command.startswith('ros2_ws/neck-run graph'):
            for process in background:
                assert process.stop(signal.SIGINT) == 0, process.output
            background = []
        if long_running:
            process = ManagedProcess(['bash', '-c', shell], env, command[:40])
            processes.append(process)
            background.append(process)
            outputs[command] = process
            for key, pattern in READY.items():
                if key in command:
                    process.wait_for_line(pattern, timeout=60)
            if 'bag record' in command:
                time.sleep(3.0)  # record a few seconds, then Ctrl-C as the README says
                assert process.stop(signal.SIGINT) == 0, process.output
                background.remove(process)
            continue
        result = subprocess.run(['bash', '-c', shell], cwd=tmp_path, env=env,
                                capture_output=True, text=True, timeout=600)
        assert result.returncode == 0, (command, result.stdout[-2000:], result.stderr[-2000:])
        outputs[command] = result.stdout
    echo = next(v for k, v in outputs.items() if 'echo /neck/muscle_activations' in k)
    assert any(line.strip() == '0' for line in echo.lines), echo.output  # STATUS_OK answers
    info = next(v for k, v in outputs.items() if k.startswith('ros2 bag info'))
    assert 'Topic: /neck/head_wrench' in info
    graph = outputs[commands[-1][0]]
    assert 'experiment: protocol complete' in graph, graph[-3000:]


@pytest.fixture(autouse=True)
def _cwd(tmp_path, monkeypatch):
    """Background commands start in the test's folder too."""
    monkeypatch.chdir(tmp_path)
