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
