"""The executor the project's nodes spin with: NECK_EXECUTOR picks it, a bad value is refused."""

import os

from neck_bringup.dds import confine_to_loopback
from neck_bringup.testing import start_runner, unique_domain_id
import pytest


@pytest.fixture
def context():
    """Yield an rclpy context in a domain of its own, DDS on loopback."""
    import rclpy
    confine_to_loopback(os.environ)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=unique_domain_id())
    yield context
    context.try_shutdown()


@pytest.mark.parametrize('value, expected', [(None, 'EventsExecutor'), ('', 'EventsExecutor'),
                                             ('events', 'EventsExecutor'),
                                             ('single', 'SingleThreadedExecutor')])
def test_neck_executor_picks_the_executor(context, monkeypatch, value, expected):
    """Unset or 'events': rclpy's EventsExecutor (the pinned wheels have it); 'single'."""
    from neck_sim.node_support import make_executor
    if value is None:
        monkeypatch.delenv('NECK_EXECUTOR', raising=False)
    else:
        monkeypatch.setenv('NECK_EXECUTOR', value)
    executor = make_executor(context=context)
    try:
        assert type(executor).__name__ == expected
    finally:
        executor.shutdown()


def test_an_unknown_executor_is_refused_by_name(context, monkeypatch):
    """A typo is an error that names the choices, not a silent fallback."""
    from neck_sim.node_support import make_executor
    monkeypatch.setenv('NECK_EXECUTOR', 'multi')
    with pytest.raises(ValueError, match="events, single, got 'multi'"):
        make_executor(context=context)


def test_a_node_with_an_unknown_executor_says_so_in_one_line(processes):
    """NECK_EXECUTOR=multi: the allocator starts nothing, one [FATAL] line, exit 1."""
    process = start_runner(['node', 'neck_muscle_allocator', 'allocator'], unique_domain_id(),
                           name='allocator', extra_env={'NECK_EXECUTOR': 'multi'})
    processes.append(process)
    assert process.process.wait(60) == 1
    process.stop()
    assert any('[FATAL]' in line and "got 'multi'" in line
               for line in process.output.splitlines()), process.output
    assert 'Traceback' not in process.output, process.output
