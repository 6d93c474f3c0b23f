"""Fixtures of the system tests: a DDS domain per test, nodes started through the runner."""

import pathlib

from neck_bringup.testing import TopicProbe, unique_domain_id
import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]


@pytest.fixture
def domain_id():
    """A ROS_DOMAIN_ID of the test's own."""
    return unique_domain_id()


@pytest.fixture
def probe(domain_id):
    """An rclpy node in the test's domain; closed after the test."""
    instance = TopicProbe(domain_id)
    yield instance
    instance.close()


@pytest.fixture
def processes():
    """Collects started ManagedProcess objects and stops whatever is still running."""
    started = []
    yield started
    for process in started:
        if process.process.poll() is None:
            process.stop()
