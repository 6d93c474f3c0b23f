"""
How sweeps scale: variants per second on 1 and 2 local cores, and where a variant's time goes.

For each study kind (default: the one-at-a-time MVC study and the dynamic-check study) the
sweep runs twice on a local Ray (python -m neck_bringup.sweep, loopback-only namespace), with
--num-cpus 1 and 2, into fresh temporary results files. Printed per run: variants, wall time
(Ray's start included), end-to-end variants/s, and the mean per-variant cost of each stage
(static model build, MVC LPs, moment arms, dynamic check) read from the results' timing
columns; last, the speed-up from 1 to 2 cores and the cores a study of a given size needs.

Usage: python benchmarks/sweep_scaling.py [--sweeps config/sweeps/a.yaml ...] [--cpus 1 2]
"""

import argparse
import csv
import pathlib
import subprocess
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
STAGES = ('t_static_s', 't_mvc_s', 't_moment_arms_s', 't_dynamic_s', 't_total_s')


def run_sweep(description, cpus, out):
    """Run one sweep; return (wall time [s], rows of the results file)."""
    started = time.monotonic()
    done = subprocess.run([sys.executable, '-m', 'neck_bringup.sweep', str(description),
                           '--out', str(out), '--num-cpus', str(cpus)], cwd=REPO,
                          capture_output=True, text=True)
    wall = time.monotonic() - started
    if done.returncode != 0:
        raise RuntimeError(f'{description} on {cpus} cpus failed:\n{done.stderr[-2000:]}')
    with open(out, newline='') as handle:
        return wall, list(csv.DictReader(handle))


def main():
    """Run the sweeps on each core count and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--sweeps', nargs='+', default=[
        str(REPO / 'config/sweeps/one_at_a_time.yaml'),
        str(REPO / 'config/sweeps/dynamic_check.yaml')])
    parser.add_argument('--cpus', nargs='+', type=int, default=[1, 2])
    args = parser.parse_args()
    print(f'{"sweep":16s} {"cpus":>4s} {"variants":>8s} {"wall s":>7s} {"var/s":>6s} '
          + ' '.join(f'{s[2:-2]:>11s}' for s in STAGES) + '   (mean s per variant)')
    rates = {}
    with tempfile.TemporaryDirectory() as tmp:
        for description in args.sweeps:
            name = pathlib.Path(description).stem
            for cpus in args.cpus:
                wall, rows = run_sweep(description, cpus, pathlib.Path(tmp) / f'{name}{cpus}.csv')
                ok = [r for r in rows if r['status'] == 'ok']
                means = [sum(float(r[s]) for r in ok) / max(len(ok), 1) for s in STAGES]
                rates[(name, cpus)] = len(rows) / wall
                print(f'{name:16s} {cpus:4d} {len(rows):8d} {wall:7.1f} {len(rows) / wall:6.2f} '
                      + ' '.join(f'{m:11.3f}' for m in means), flush=True)
    for name in dict.fromkeys(n for n, _ in rates):
        base = rates.get((name, min(args.cpus)))
        for cpus in args.cpus:
            if cpus != min(args.cpus) and base:
                print(f'{name}: {cpus} cpus / {min(args.cpus)} cpu = '
                      f'{rates[(name, cpus)] / base:.2f}x')
    print('cores needed for N variants in T seconds ~ N / (T * rate per core); rate per core '
          'from the 1-cpu rows above (the 2-cpu speed-up shows how far it holds)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
