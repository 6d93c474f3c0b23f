"""
DDS stays on loopback: no packet off it, no receiving socket off it, no outsider let in.

- tcpdump listens on every interface for RTPS traffic of the test's domain (its UDP port
  range) that is not between two loopback addresses while the demo graph runs. CI installs
  tcpdump; without it (a developer machine) that test is skipped, except under CI.
- The nodes' sockets (`ss -uanp`): every port a node receives on is bound to 127.0.0.1 only.
- An outside participant (tests/dds_outsider.py: UDPv4 restricted to this host's
  non-loopback address, which is what a participant on another machine sees) discovers no
  node of a running graph and gets nothing into its bag. The same outsider against nodes
  started without the loopback profile discovers them: the control that shows the check can
  fail.
"""

import json
import os
import pathlib
import re
import shutil
import signal
import subprocess
import sys

from neck_bringup import bag_tools
from neck_bringup.dds import PROFILE_VARIABLES
from neck_bringup.testing import (ephemeral_port_start, ManagedProcess, ros_environment,
                                  rtps_ports, start_runner, unique_domain_id)
from neck_msgs.msg import MuscleActivations
import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
OUTSIDER = pathlib.Path(__file__).resolve().parent / 'dds_outsider.py'
UNCONFINED = dict.fromkeys(PROFILE_VARIABLES, '')


@pytest.fixture
def domain_id():
    """
    Return a domain of the test's own whose RTPS ports all lie below the ephemeral ports.

    rmw_fastrtps keeps send-only sockets on ephemeral ports of every interface; in a domain
    above 100 the RTPS range (7400 + 250 d) overlaps the ephemeral range, and such a socket
    could land on an RTPS port number by chance (seen once: 192.0.2.2:56036 in domain 194),
    which the port check below would take for a receiving port.
    """
    return unique_domain_id(below_port=ephemeral_port_start())


def test_the_domain_of_these_tests_lies_below_the_ephemeral_ports(domain_id):
    """The fixture's whole RTPS port range is below the first ephemeral port."""
    assert rtps_ports(domain_id).stop <= ephemeral_port_start()


def host_address():
    """Return a non-loopback IPv4 address of this host, or None."""
    listing = subprocess.run(['ip', '-4', '-o', 'addr', 'show'], capture_output=True,
                             text=True, check=False).stdout
    for address in re.findall(r'inet (\d+\.\d+\.\d+\.\d+)/', listing):
        if not address.startswith('127.'):
            return address
    return None


def start_graph(domain_id, tmp_path, extra_env=None):
    """Start the simulator and a recorder of every topic; return (processes, bag path)."""
    env = ros_environment(domain_id, extra_env)
    simulator = ManagedProcess([sys.executable, '-c', 'from neck_sim.sim_node import main; '
                                'main()'], env, 'simulator')
    bag = tmp_path / 'bag'
    recorder = ManagedProcess([sys.executable, '-m', 'neck_bringup.recorder_node',
                               '--ros-args', '-p', f'output:={bag}'], env, 'recorder')
    simulator.wait_for_line(r'muscles, nv')
    recorder.wait_for_line(r'recording /clock')
    return [simulator, recorder], bag


def run_outsider(domain_id, address, duration=4.0):
    """Run the outsider for `duration` s; return what it discovered."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    result = subprocess.run([sys.executable, str(OUTSIDER), address, str(duration)],
                            env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


def udp_sockets(pids):
    """Return [(address, port)] of the UDP sockets held by the processes `pids`."""
    listing = subprocess.run(['ss', '-uanpH'], capture_output=True, text=True,
                             check=True).stdout
    sockets = []
    for line in listing.splitlines():
        if not any(f'pid={pid},' in line for pid in pids):
            continue
        local = line.split()[3]
        address, _, port = local.rpartition(':')
        sockets.append((address.strip('[]'), int(port)))
    return sockets


@pytest.mark.parametrize('confined', [True, False], ids=['loopback_profile', 'control'])
def test_outside_participant_gets_nothing(domain_id, tmp_path, processes, confined):
    """Confined nodes: the outsider discovers none and its messages are not recorded."""
    address = host_address()
    if address is None:
        pytest.skip('this host has no non-loopback IPv4 address to play the outsider on')
    started, bag = start_graph(domain_id, tmp_path, None if confined else UNCONFINED)
    processes.extend(started)
    seen = run_outsider(domain_id, address)
    for process in started:
        assert process.stop() == 0, process.output
    recorded = bag_tools.topic_counts(bag)
    if confined:
        assert seen['nodes'] == [], seen
        assert '/clock' not in seen['topics'], seen
        assert '/outsider_probe' not in recorded, recorded
    else:
        assert 'neck_simulator' in seen['nodes'], seen
        assert recorded.get('/outsider_probe', 0) > 0, recorded


def test_nodes_receive_on_loopback_only(domain_id, tmp_path, processes):
    """Every port a node receives on is bound to 127.0.0.1, none on another interface."""
    started, _ = start_graph(domain_id, tmp_path)
    processes.extend(started)
    sockets = udp_sockets([p.process.pid for p in started])
    for process in started:
        assert process.stop() == 0, process.output
    listing = '\n'.join(f'{a}:{p}' for a, p in sockets)
    receiving = {port for address, port in sockets if address == '127.0.0.1'}
    assert receiving, 'no loopback socket found: ss output not understood?\n' + listing
    elsewhere = [(a, p) for a, p in sockets if a != '127.0.0.1']
    # rmw_fastrtps' own LOCALHOST transport keeps send-only sockets (ephemeral ports, one per
    # interface, announced in no locator); none may share a receiving port or sit in the
    # domain's RTPS port range.
    for address, port in elsewhere:
        assert port not in receiving, f'{address}:{port} receives off loopback\n' + listing
        assert port not in rtps_ports(domain_id), f'{address}:{port} is an RTPS port\n' + listing


def test_no_dds_packets_off_loopback(domain_id, probe, processes, tmp_path):
    """Zero UDP packets to or from non-loopback addresses during a graph run."""
    tcpdump = shutil.which('tcpdump')
    if tcpdump is None:
        if os.environ.get('CI'):
            pytest.fail('tcpdump is required under CI (.ci/run installs it)')
        pytest.skip('tcpdump not installed')
    capture = tmp_path / 'capture.pcap'
    ports = rtps_ports(domain_id)  # every port of the domain's RTPS traffic
    port_filter = f'udp and portrange {ports.start}-{ports.stop - 1}'
    sniffer = subprocess.Popen(
        [tcpdump, '-i', 'any', '-n', '-U', '-w', str(capture),
         port_filter],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        probe.subscribe('/neck/muscle_activations', MuscleActivations)
        runner = start_runner(['graph', str(REPO / 'config' / 'demo_graph.yaml')], domain_id)
        processes.append(runner)
        probe.wait_for('/neck/muscle_activations', count=40)
        assert runner.stop() == 0, runner.output
    finally:
        sniffer.send_signal(signal.SIGINT)
        _, err = sniffer.communicate(timeout=30)
    assert capture.exists(), err
    loopback = read_capture(tcpdump, capture, 'src net 127.0.0.0/8 and dst net 127.0.0.0/8')
    elsewhere = read_capture(tcpdump, capture,
                             'not (src net 127.0.0.0/8 and dst net 127.0.0.0/8)')
    # The capture works: discovery on loopback was seen (a control against a dead sniffer).
    assert loopback, 'no DDS packets seen even on loopback: capture not working? ' + err
    assert elsewhere == [], 'DDS traffic off loopback:\n' + '\n'.join(elsewhere[:20])


def read_capture(tcpdump, capture, expression):
    """Return the packet lines of `capture` that match the filter `expression`."""
    listing = subprocess.run([tcpdump, '-n', '-r', str(capture), expression],
                             capture_output=True, text=True, check=True)
    return [line for line in listing.stdout.splitlines() if line.strip()]
