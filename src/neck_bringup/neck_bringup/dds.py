"""
Keep DDS on this machine: the environment every process of the workspace starts with.

Two layers, both needed:

- ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: a participant looks for peers on 127.0.0.1 only.
- The Fast DDS profile config/dds/fastdds_loopback.xml: shared memory plus UDPv4 restricted
  to 127.0.0.1, so every receiving socket binds to loopback and only loopback locators are
  announced. Without it Fast DDS binds 0.0.0.0 and the eth0 address and an outside
  participant that knows the host's address can join the graph.

rmw_fastrtps adds one UDPv4 transport of its own in LOCALHOST mode (after the profile's, so
the profile's transport takes every receiving port first); that transport keeps send-only
sockets on ephemeral ports of every interface, used for no locator (tests/test_dds_loopback).
No rclpy here.
"""

import os
import pathlib
import socket

PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
PROFILE_RELATIVE = pathlib.Path('config') / 'dds' / 'fastdds_loopback.xml'


def loopback_profile():
    """Return the path of the loopback Fast DDS profile (NECK_REPO first, then the source)."""
    roots = []
    if os.environ.get('NECK_REPO'):
        roots.append(pathlib.Path(os.environ['NECK_REPO']))
    roots.append(pathlib.Path(__file__).resolve().parents[3])
    for root in roots:
        candidate = root / PROFILE_RELATIVE
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(
        f'{PROFILE_RELATIVE} not found under {", ".join(str(r) for r in roots)}: set NECK_REPO '
        'to the repository (source ros2_ws/env.sh)')


# Domains the main job picks from: apart from the tests' 1-200 (neck_bringup.testing) and from
# an interactive shell's domain; ROS 2 documents 215-232 as usable on Linux.
MAIN_JOB_DOMAINS = range(215, 233)
# A domain is reserved by holding a TCP socket on 127.0.0.1:RESERVATION_PORT_BASE + id (the
# idea of ros-jazzy-domain-coordinator, which binds every interface instead).
RESERVATION_PORT_BASE = 34000


def reserve_domain(candidates=MAIN_JOB_DOMAINS):
    """
    Return (domain_id, reservation) for the first domain no other process of ours holds.

    `reservation` is a bound socket: keep it open as long as the domain is in use. Raises
    RuntimeError if every candidate is taken.
    """
    for domain in candidates:
        reservation = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            reservation.bind(('127.0.0.1', RESERVATION_PORT_BASE + domain))
            return domain, reservation
        except OSError:
            reservation.close()
    raise RuntimeError('every candidate ROS domain is in use by another run')


def confine_to_loopback(env):
    """
    Add the loopback settings to the environment mapping `env` (changed in place, returned).

    A profile already named in `env` is kept (a user's own confinement); the discovery range
    is always LOCALHOST.
    """
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    profile = str(loopback_profile())
    for variable in PROFILE_VARIABLES:
        env.setdefault(variable, profile)
    return env
