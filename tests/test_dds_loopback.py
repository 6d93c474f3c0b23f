"""
No DDS traffic leaves the loopback interface while the graph runs.

tcpdump listens on every interface for RTPS traffic of the test's domain (its UDP port
range) that is not between two loopback addresses, while the transport demo graph runs for a few seconds. CI
installs tcpdump; without it (a developer machine) the test is skipped, except under CI.
"""

import os
import pathlib
import shutil
import signal
import subprocess

from neck_bringup.testing import start_runner
from neck_msgs.msg import MuscleActivations
import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]



def test_no_dds_packets_off_loopback(domain_id, probe, processes, tmp_path):
    """Zero UDP packets to or from non-loopback addresses during a graph run."""
    tcpdump = shutil.which('tcpdump')
    if tcpdump is None:
        if os.environ.get('CI'):
            pytest.fail('tcpdump is required under CI (.ci/run installs it)')
        pytest.skip('tcpdump not installed')
    capture = tmp_path / 'capture.pcap'
    # RTPS ports of a domain d: 7400 + 250 d + {0, 1} (multicast), + 10 + 2 i, + 11 + 2 i
    # (unicast of participant i): all within [7400 + 250 d, 7400 + 250 (d + 1)).
    base = 7400 + 250 * domain_id
    port_filter = f'udp and portrange {base}-{base + 249}'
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
