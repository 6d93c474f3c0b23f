"""
Test harness: start nodes as subprocesses in a DDS domain of their own, wait on events.

Used by the system tests in tests/ and by package tests. Every process started here gets
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the harness' ROS_DOMAIN_ID; waiting is done on
events (an output line seen, a message received), each with a timeout, never by sleeping.
"""

import itertools
import os
import pathlib
import re
import signal
import subprocess
import sys
import threading
import time

from neck_bringup.dds import confine_to_loopback, reserve_domain

RTPS_PORT_BASE, RTPS_DOMAIN_GAIN = 7400, 250  # DDSI-RTPS default port mapping: PB, DG


def rtps_ports(domain_id):
    """
    Return range(first, end) of the UDP ports DDS uses in `domain_id` (default mapping).

    Multicast PB + DG d + {0, 1}, unicast of participant i PB + DG d + {10, 11} + 2 i: all
    within [PB + DG d, PB + DG (d + 1)).
    """
    first = RTPS_PORT_BASE + RTPS_DOMAIN_GAIN * domain_id
    return range(first, first + RTPS_DOMAIN_GAIN)


def ephemeral_port_start():
    """Return the lowest port the kernel hands out as ephemeral (32768 if unreadable)."""
    try:
        return int(pathlib.Path('/proc/sys/net/ipv4/ip_local_port_range').read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 32768


_domain_counter = itertools.count()
_reservations = []  # held until the process ends: no other test process gets these domains


def unique_domain_id(below_port=None):
    """
    Return a ROS domain id (1..200) no other process of the project holds.

    Candidates start at a pid-dependent place; each is reserved through
    neck_bringup.dds.reserve_domain (a loopback socket), so concurrent test processes and
    main jobs (215-232) never share a domain. below_port: only domains whose whole RTPS port
    range (7400 + 250 d ... + 249, the DDS standard's default mapping) lies below that port,
    e.g. below the kernel's ephemeral ports (ephemeral_port_start), so that no ephemeral
    socket can sit in the domain's range.
    """
    start = (os.getpid() * 7 + next(_domain_counter) * 13) % 200
    candidates = [1 + (start + k) % 200 for k in range(200)]
    if below_port is not None:
        candidates = [d for d in candidates if rtps_ports(d).stop <= below_port]
    domain, reservation = reserve_domain(candidates)
    _reservations.append(reservation)
    return domain


def ros_environment(domain_id, extra=None):
    """Return os.environ plus the DDS-confinement settings for `domain_id`."""
    env = confine_to_loopback(dict(os.environ))
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['PYTHONUNBUFFERED'] = '1'
    env.update(extra or {})
    return env


class ManagedProcess:
    """A subprocess whose output lines are collected and can be waited for."""

    def __init__(self, argv, env, name='process'):
        """Start `argv` with `env` in a new process group."""
        self.name = name
        self.lines = []
        self._cond = threading.Condition()
        self.process = subprocess.Popen(
            argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, text=True, errors='replace', bufsize=1,
            start_new_session=True)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.process.stdout:
            with self._cond:
                self.lines.append(line.rstrip('\n'))
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    @property
    def output(self):
        """Return everything printed so far."""
        with self._cond:
            return '\n'.join(self.lines)

    def wait_for_line(self, pattern, timeout=30.0):
        """Block until a line matches regex `pattern`; return the match or raise TimeoutError."""
        regex = re.compile(pattern)
        deadline = time.monotonic() + timeout
        checked = 0
        with self._cond:
            while True:
                for line in self.lines[checked:]:
                    match = regex.search(line)
                    if match:
                        return match
                checked = len(self.lines)
                remaining = deadline - time.monotonic()
                if remaining <= 0 or (self.process.poll() is not None
                                      and not self._reader.is_alive()):
                    raise TimeoutError(f'{self.name}: no line matching {pattern!r} '
                                       f'within {timeout} s; output:\n' + self.output)
                self._cond.wait(min(remaining, 0.5))

    def stop(self, signum=signal.SIGINT, timeout=30.0):
        """Send `signum` to the process group and return the exit code."""
        if self.process.poll() is None:
            try:
                os.killpg(self.process.pid, signum)
            except ProcessLookupError:
                pass
        try:
            code = self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.process.pid, signal.SIGKILL)
            code = self.process.wait(5)
        self._reader.join(timeout=5)
        return code

    def signal_only_leader(self, signum):
        """Send `signum` to the process itself (as a terminal or supervisor would)."""
        self.process.send_signal(signum)


def start_runner(arguments, domain_id, name='runner', extra_env=None):
    """Start `python -m neck_bringup.runner ARGUMENTS` in `domain_id`."""
    argv = [sys.executable, '-m', 'neck_bringup.runner', *arguments]
    return ManagedProcess(argv, ros_environment(domain_id, extra_env), name)


class TopicProbe:
    """
    An rclpy node in the test process, in its own context and domain.

    Subscribes and publishes on behalf of a test; `wait_for(topic, count)` blocks on an event
    until `count` messages arrived.
    """

    def __init__(self, domain_id):
        """Create the context, node and a background executor."""
        from neck_sim.node_support import make_executor
        import rclpy
        # Before the first participant of this process: Fast DDS reads its profile once.
        confine_to_loopback(os.environ)
        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('test_probe', context=self.context)
        self.executor = make_executor(context=self.context)  # the nodes' executor
        self.executor.add_node(self.node)
        self.received = {}
        self._cond = threading.Condition()
        self._spin = threading.Thread(target=self._spin_loop, daemon=True)
        self._running = True
        self._spin.start()

    def _spin_loop(self):
        while self._running and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def subscribe(self, topic, msg_type, qos=10):
        """Collect every message of `topic` into self.received[topic]."""
        self.received.setdefault(topic, [])

        def callback(msg):
            with self._cond:
                self.received[topic].append(msg)
                self._cond.notify_all()
        return self.node.create_subscription(msg_type, topic, callback, qos)

    def wait_for(self, topic, count=1, timeout=30.0):
        """Block until `count` messages of `topic` arrived; return them or raise TimeoutError."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while len(self.received.get(topic, [])) < count:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise TimeoutError(f'{topic}: {len(self.received.get(topic, []))} of '
                                       f'{count} messages within {timeout} s')
                self._cond.wait(min(remaining, 0.5))
            return list(self.received[topic])

    def wait_for_subscribers(self, publisher, count=1, timeout=30.0):
        """Block until `publisher` has `count` matched subscriptions (discovery event)."""
        deadline = time.monotonic() + timeout
        while publisher.get_subscription_count() < count:
            if time.monotonic() > deadline:
                raise TimeoutError(f'{publisher.topic_name}: no subscriber within {timeout} s')
            time.sleep(0.02)

    def close(self):
        """Stop spinning and shut the context down."""
        self._running = False
        self._spin.join(timeout=5)
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
