"""
Parameter sweeps on Ray: every variant one task, results streamed to CSV, resumable.

    python -m neck_bringup.sweep config/sweeps/one_at_a_time.yaml [--out FILE]
        [--num-cpus N] [--address ADDRESS] [--retry-failed]
    make sweep SWEEP=config/sweeps/one_at_a_time.yaml

The description is checked completely before anything starts (neck_bringup.sweep_spec;
exit 2 with the file and field). Locally (no --address) Ray runs on this machine only: the
runner re-executes itself in a fresh network namespace that has nothing but the loopback
interface (`unshare --user --net`, no privileges needed), so every Ray port, whatever
address Ray binds, is reachable from this namespace's loopback only; no dashboard, no usage
statistics. With --address the tasks go to that existing cluster.

Each variant is evaluated by neck_bringup.sweep_variant.evaluate in a task of its own; rows
are appended to the results file as the tasks finish (default reports/sweeps/<name>.csv):
variant_id, status (ok | failed), error, the dynamic model's hash, the parameters, the
outputs and the per-stage times. A re-run skips the variants already in the file (failed
ones too, unless --retry-failed) if they were computed with the current model; a file
computed with another model (or with no model hash) is moved aside to
<name>.stale-<hash>.csv and every variant runs again. A progress line on stderr shows
done / failed / rate / time left; the last line on stdout is
`sweep: N variants, M failed, X variants/s`.
"""

import argparse
import csv
import os
import pathlib
import shutil
import socket
import struct
import subprocess
import sys
import time

from neck_bringup import sweep_spec, sweep_variant

ISOLATED_ENV = 'NECK_SWEEP_ISOLATED'
BASE_COLUMNS = ['variant_id', 'status', 'error', 'model_hash']
ERROR_LIMIT = 300  # characters of a failed variant's error kept in the file


class SweepRunError(RuntimeError):
    """The sweep cannot run (results file of another sweep, isolation unavailable)."""


def result_columns(sweep):
    """Return the results file's columns for `sweep`."""
    return (BASE_COLUMNS + list(sweep.parameters)
            + sweep_variant.output_columns(sweep.outputs))


def current_model_hash():
    """Return the hash of the dynamic model the shipped static models were built from."""
    from neck_muscle_allocator.static_model import StaticModel
    return StaticModel.load().model_hash


def read_done(path, columns, retry_failed=False, model_hash=None):
    """
    Return the variant ids already in the results file `path` (checked against columns).

    With `model_hash`, a file whose rows were computed with another dynamic model (or that
    records none) is stale: it is renamed to <name>.stale-<its hash>.csv, with a message on
    stdout, and nothing counts as done.
    """
    path = pathlib.Path(path)
    if not path.is_file() or path.stat().st_size == 0:
        return set()
    with open(path, newline='') as handle:
        reader = csv.DictReader(handle)
        fields = reader.fieldnames or []
        rows = list(reader)
    hashes = {row.get('model_hash') or 'none' for row in rows} if 'model_hash' in fields else {
        'none'}
    if model_hash is not None and (hashes - {model_hash}):
        old = sorted(hashes - {model_hash})[0][:12]
        stale = path.with_name(f'{path.stem}.stale-{old}{path.suffix}')
        path.rename(stale)
        print(f'{path}: computed with model {old}, not the current {model_hash[:12]}; moved to '
              f'{stale}, every variant runs again', flush=True)
        return set()
    if fields != columns:
        raise SweepRunError(f'{path} holds the results of another sweep description '
                            '(other columns); use another --out or remove it')
    return {row['variant_id'] for row in rows
            if row['status'] == 'ok' or (row['status'] == 'failed' and not retry_failed)}


def run_one(parameters, outputs, dynamic):
    """Evaluate one variant; return (status, error, figures) whatever happens in it."""
    try:
        return 'ok', '', sweep_variant.evaluate(parameters, outputs, dynamic)
    except Exception as error:  # a failing variant is recorded, it does not stop the sweep
        return 'failed', f'{type(error).__name__}: {error}'[:ERROR_LIMIT], {}


def _format(value):
    if isinstance(value, float):
        return f'{value:.10g}'
    return str(value)


class Progress:
    """A one-line progress display on stderr: done / failed / rate / time left."""

    def __init__(self, total, stream=sys.stderr):
        """Start the clock for `total` variants."""
        self.total, self.stream = total, stream
        self.done = self.failed = 0
        self.started = time.monotonic()
        self.tty = hasattr(stream, 'isatty') and stream.isatty()
        self.last_print = 0.0

    def rate(self):
        """Return the variants finished per second so far."""
        elapsed = time.monotonic() - self.started
        return self.done / elapsed if elapsed > 0 else 0.0

    def update(self, failed):
        """Count one finished variant and redraw (at most once a second when not a tty)."""
        self.done += 1
        self.failed += failed
        now = time.monotonic()
        if not self.tty and now - self.last_print < 1.0 and self.done < self.total:
            return
        self.last_print = now
        rate = self.rate()
        left = (self.total - self.done) / rate if rate > 0 else float('inf')
        width = 30
        filled = int(width * self.done / max(self.total, 1))
        line = (f'[{"#" * filled}{"." * (width - filled)}] {self.done}/{self.total} done, '
                f'{self.failed} failed, {rate:.2f} variants/s, {left:.0f} s left')
        self.stream.write(('\r' if self.tty else '') + line + ('' if self.tty else '\n'))
        if self.tty and self.done == self.total:
            self.stream.write('\n')
        self.stream.flush()


def _loopback_up():
    """Bring up `lo` in this (new) network namespace (SIOCGIFFLAGS / SIOCSIFFLAGS)."""
    import fcntl
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        request = struct.pack('16sH22x', b'lo', 0)  # struct ifreq (40 bytes)
        flags = struct.unpack('16sH', fcntl.ioctl(sock, 0x8913, request)[:18])[1]
        fcntl.ioctl(sock, 0x8914, struct.pack('16sH22x', b'lo', flags | 0x1))  # IFF_UP


def interfaces():
    """Return the names of this network namespace's interfaces."""
    return [name for _, name in socket.if_nameindex()]


def reexec_isolated(argv):
    """Run this command again in a loopback-only network namespace; return its exit code."""
    unshare = shutil.which('unshare')
    if unshare is None:
        raise SweepRunError('unshare (util-linux) is not installed: a local sweep needs it to '
                            'keep Ray on loopback; pass --address to use an existing cluster')
    environment = dict(os.environ, **{ISOLATED_ENV: '1'})
    command = [unshare, '--user', '--map-root-user', '--net', sys.executable, '-m',
               'neck_bringup.sweep', *argv]
    try:
        return subprocess.call(command, env=environment)
    except KeyboardInterrupt:
        return 130


def check_reachable(address, timeout=5.0):
    """Raise ConnectionError unless host:port of `address` accepts a TCP connection."""
    if address == 'auto':
        return
    host_port = address.split('://', 1)[-1]
    host, _, port = host_port.rpartition(':')
    try:
        with socket.create_connection((host or '127.0.0.1', int(port)), timeout=timeout):
            pass
    except (OSError, ValueError) as error:  # Ray itself would retry for minutes
        raise ConnectionError(f'{host_port} does not answer ({error})') from None


def start_ray(address, num_cpus):
    """Connect to `address`, or start Ray on this machine (loopback namespace, no dashboard)."""
    os.environ.setdefault('RAY_USAGE_STATS_ENABLED', '0')
    import ray
    if address:
        check_reachable(address)
        ray.init(address=address, log_to_driver=False)
    else:
        ray.init(num_cpus=num_cpus, include_dashboard=False, _node_ip_address='127.0.0.1',
                 log_to_driver=False, configure_logging=False)
    return ray


def run(sweep, out, num_cpus=None, address=None, retry_failed=False, progress_stream=None):
    """
    Run the variants of `sweep` not yet in `out` on Ray; return (total, failed, rate).

    total and failed count the variants run now; rate [variants/s] is theirs.
    """
    columns = result_columns(sweep)
    out = pathlib.Path(out)
    model_hash = current_model_hash()
    done = read_done(out, columns, retry_failed, model_hash)
    every = sweep_spec.variants(sweep)
    todo = [v for v in every if sweep_spec.variant_id(v) not in done]
    skipped = len(every) - len(todo)
    if skipped:
        print(f'sweep {sweep.name}: {skipped} variants already in {out}, skipped', flush=True)
    if not todo:
        return 0, 0, 0.0
    ray = start_ray(address, num_cpus or os.cpu_count())
    try:
        task = ray.remote(run_one)
        out.parent.mkdir(parents=True, exist_ok=True)
        fresh = not out.is_file() or out.stat().st_size == 0
        progress = Progress(len(todo), progress_stream or sys.stderr)
        limit = 2 * int(ray.cluster_resources().get('CPU', 1))
        pending, waiting = {}, list(todo)
        with open(out, 'a', newline='') as handle:
            writer = csv.DictWriter(handle, columns, lineterminator='\n')
            if fresh:
                writer.writeheader()
            while waiting or pending:
                while waiting and len(pending) < limit:
                    parameters = waiting.pop(0)
                    pending[task.remote(parameters, sweep.outputs, sweep.static_dynamic)] = (
                        parameters)
                ready, _ = ray.wait(list(pending), num_returns=1)
                parameters = pending.pop(ready[0])
                try:
                    status, error, figures = ray.get(ready[0])
                except Exception as failure:  # the worker itself died
                    status, error, figures = 'failed', f'task lost: {failure}'[:ERROR_LIMIT], {}
                row = {'variant_id': sweep_spec.variant_id(parameters), 'status': status,
                       'error': error.replace('\n', ' '), 'model_hash': model_hash}
                row.update({k: _format(v) for k, v in parameters.items()})
                row.update({k: _format(v) for k, v in figures.items() if k in columns})
                writer.writerow(row)
                handle.flush()
                progress.update(status != 'ok')
        return len(todo), progress.failed, progress.rate()
    finally:
        ray.shutdown()


def main(argv=None):
    """Check the description, isolate the network if local, run, print the last line."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('sweep', help='sweep description (config/sweeps/*.yaml)')
    parser.add_argument('--out', help='results CSV (default reports/sweeps/<name>.csv in the '
                        'current directory)')
    parser.add_argument('--num-cpus', type=int, default=None,
                        help='CPUs of the local Ray (default: all)')
    parser.add_argument('--address', default=None,
                        help="an existing Ray cluster: 'auto' (the one this machine runs), "
                        'host:port of its head, or ray://host:10001')
    parser.add_argument('--retry-failed', action='store_true',
                        help='run the variants that failed before again')
    args = parser.parse_args(argv)
    if args.num_cpus is not None and args.num_cpus < 1:
        parser.error('--num-cpus must be at least 1')
    try:
        from neck_muscle_allocator.static_model import StaticModel
        groups = set(StaticModel.load().muscle_groups)
        sweep = sweep_spec.load_sweep(args.sweep, muscle_groups=groups)
        out = pathlib.Path(args.out or pathlib.Path('reports', 'sweeps', f'{sweep.name}.csv'))
        read_done(out, result_columns(sweep), model_hash=current_model_hash())
    except (sweep_spec.SweepError, SweepRunError) as error:
        print(f'sweep: {error}', file=sys.stderr)
        return 2
    if not args.address and os.environ.get(ISOLATED_ENV) != '1':
        try:
            return reexec_isolated(argv)
        except SweepRunError as error:
            print(f'sweep: {error}', file=sys.stderr)
            return 2
    if not args.address:
        _loopback_up()
        if interfaces() != ['lo']:
            print(f'sweep: not isolated (interfaces {interfaces()}); refusing to start Ray',
                  file=sys.stderr)
            return 2
    started = time.monotonic()
    try:
        total, failed, _ = run(sweep, out, args.num_cpus, args.address, args.retry_failed)
    except ConnectionError as error:
        print(f'sweep: cannot reach the Ray cluster {args.address}: {error}', file=sys.stderr)
        return 2
    elapsed = time.monotonic() - started
    print(f'results: {out}')
    print(f'sweep: {total} variants, {failed} failed, '
          f'{total / elapsed if elapsed > 0 and total else 0.0:.2f} variants/s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
