"""A smoke sweep on a local Ray: loopback-only namespace, a failing variant, resumption."""

import csv
import pathlib
import subprocess
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]


def run(args, timeout=240):
    """Run the sweep command; return (exit code, stdout, stderr)."""
    done = subprocess.run([sys.executable, '-m', 'neck_bringup.sweep', *args], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)
    return done.returncode, done.stdout, done.stderr


@pytest.fixture(scope='module')
def smoke(tmp_path_factory):
    """Run a three-variant sweep (one broken static model file) once; return its paths."""
    tmp = tmp_path_factory.mktemp('sweep')
    broken = tmp / 'broken.npz'
    broken.write_bytes(b'PK\x03\x04 truncated')
    description = tmp / 'smoke.yaml'
    description.write_text(
        'name: smoke_test\nsampling: {method: one_at_a_time}\noutputs: [mvc]\nparameters:\n'
        '  sigma_max: {nominal: 7.0e+5, low: 6.3e+5, high: 7.7e+5}\n'
        f'  static_model: {{nominal: paper, values: [{broken}]}}\n')
    out = tmp / 'results.csv'
    code, stdout, stderr = run([str(description), '--out', str(out), '--num-cpus', '2'])
    return description, out, code, stdout, stderr


def test_smoke_sweep_records_every_variant(smoke):
    """Four variants, one failed with its error, the last line as documented."""
    _, out, code, stdout, stderr = smoke
    assert code == 0, stderr[-2000:]
    assert stdout.strip().splitlines()[-1].startswith('sweep: 4 variants, 1 failed, ')
    with open(out, newline='') as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 4
    failed = [r for r in rows if r['status'] == 'failed']
    assert len(failed) == 1 and 'broken.npz' in failed[0]['error']
    ok = {float(r['sigma_max']): float(r['mvc_full.flexion']) for r in rows
          if r['status'] == 'ok' and r['static_model'] == 'paper'}
    assert ok[7.7e5] > ok[7.0e5] > ok[6.3e5] > 0
    assert 'variants/s' in stderr  # the progress line


def test_rerun_skips_what_is_done(smoke):
    """A second run evaluates nothing and leaves the file as it was."""
    description, out, _, _, _ = smoke
    before = out.read_text()
    code, stdout, _ = run([str(description), '--out', str(out)])
    assert code == 0
    assert '4 variants already in' in stdout
    assert stdout.strip().splitlines()[-1].startswith('sweep: 0 variants, 0 failed')
    assert out.read_text() == before


def test_bad_description_exits_2_before_ray(tmp_path):
    """A bad field: exit 2 naming it, no results file."""
    description = tmp_path / 'bad.yaml'
    description.write_text('name: bad\nsampling: {method: grid}\n'
                           'parameters: {sigma_max: {values: [-5]}}\n')
    out = tmp_path / 'r.csv'
    code, _, stderr = run([str(description), '--out', str(out)], timeout=60)
    assert code == 2 and 'parameters.sigma_max.values[0]' in stderr
    assert not out.exists()


def test_ray_sees_only_loopback():
    """Inside the sweep's namespace the only interface is lo (checked by the runner too)."""
    code = subprocess.run(
        ['unshare', '--user', '--map-root-user', '--net', sys.executable, '-c',
         'import socket; print([n for _, n in socket.if_nameindex()])'],
        capture_output=True, text=True, timeout=30)
    assert code.returncode == 0, code.stderr
    assert code.stdout.strip() == "['lo']"


def test_unreachable_cluster_exits_2(tmp_path):
    """--address of a cluster that does not answer: a clear error at once, not a hang."""
    out = tmp_path / 'r.csv'
    code, _, stderr = run([str(REPO / 'config/sweeps/smoke.yaml'), '--out', str(out),
                           '--address', '127.0.0.1:1'], timeout=60)
    assert code == 2 and 'does not answer' in stderr
