"""
Benchmark: one 258-muscle allocation, and the MVC sweep, against generic QP solvers.

In one run, on the same problems (full spinal equilibrium, 21 banded rows, 0 <= x <= 1):
  * the project's allocator (MuscleAllocator.allocate: dual Newton fast path warm-started
    from the last or the most similar solved load, daqp then proxsuite as fallbacks) as the
    node runs it (after its warm-up loads) and without the warm-up, and its proxsuite-only
    mode (set up once, bounds updated per load);
  * qpsolvers.solve_qp with each installed solver (proxqp, daqp, osqp, highs, clarabel, piqp),
    which rebuilds the problem every call (the generic way);
for a slowly varying load sequence and for random loads. Printed: median and 99th-percentile
latency, the cost relative to clarabel's and the largest equilibrium-band violation.
Then the time of the whole MVC sweep (8 directions + 2 twists, both variants) with the exact
and the stepping method.

Usage: python benchmarks/allocator_speed.py [--count N]
"""

import argparse
import os
import sys
import time
import warnings

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from neck_muscle_allocator.allocator import (  # noqa: E402, I100, I101
    DEFAULT_WARM_UP_LOADS, MuscleAllocator, MVC_DIRECTIONS)
from neck_muscle_allocator.static_model import STATIC_MODEL_FILES, StaticModel  # noqa: E402
import numpy as np  # noqa: E402, I201
import qpsolvers  # noqa: E402, I201

GENERIC = ['proxqp', 'daqp', 'osqp', 'highs', 'clarabel', 'piqp']
# HiGHS' QP solver can stall on some of the random problems: give it a time limit [s] and
# count such calls as failures.
SOLVER_OPTIONS = {'highs': {'time_limit': 2.0}}


def sequences(count, solver):
    """
    Return {name: list of 6-vector loads}: slowly varying, and random (feasible) loads.

    The slowly varying path (up to 100 N forward, 30 N sideways, 2 N m of twist) is scaled
    down as a whole where it would leave the model's strength, to 90 % of its closest
    approach to the limit, so that it stays one smooth path within strength (the atlas
    model's flexion MVC is 98 N).
    """
    slow = [np.array([60 + 40 * np.sin(k / 40), 30 * np.cos(k / 55), 0.0, 0.0, 0.0,
                      2.0 * np.sin(k / 47)]) for k in range(count)]
    reach = min(solver.max_scale(load) or 0.0 for load in slow)
    if reach < 1.0:
        print(f'slowly varying path scaled by {0.9 * reach:.3f} to stay within strength')
        slow = [0.9 * reach * load for load in slow]
    rng = np.random.default_rng(7)
    random = []
    while len(random) < count:
        load = rng.uniform(-1, 1, 6) * np.array([150, 150, 0, 4, 4, 6])
        if solver.feasible(load):
            random.append(load)
    return {'slowly varying': slow, 'random': random}


def generic_problem(solver, load):
    """Return the qpsolvers arguments of the same QP (unscaled cost)."""
    lower, upper = solver._band(load)
    return {'P': np.diag(2.0 * solver.cost_quadratic), 'q': solver.cost_linear,
            'G': np.vstack([solver.matrix, -solver.matrix]),
            'h': np.concatenate([upper, -lower]), 'lb': np.zeros(len(solver.upper)),
            'ub': solver.upper}


def stats(times):
    """Return (median, p99) in milliseconds."""
    return 1e3 * np.median(times), 1e3 * np.percentile(times, 99)


def main(argv=None):
    """Run the benchmark and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--count', type=int, default=300, help='loads per sequence')
    parser.add_argument('--static-model', default='paper', choices=sorted(STATIC_MODEL_FILES),
                        help="the static model: 'paper' (21 DOF) or 'atlas' (24 DOF)")
    args = parser.parse_args(argv)
    model = StaticModel.load(STATIC_MODEL_FILES[args.static_model])
    print(f'static model {args.static_model} ({len(model.dof_names)} DOF)')
    reference_solver = MuscleAllocator(model, 'full')
    for name, loads in sequences(args.count, reference_solver).items():
        print(f'\n{name} loads ({len(loads)}), full equilibrium:', flush=True)
        reference = []
        for load in loads:
            with warnings.catch_warnings():
                warnings.simplefilter('ignore')
                x = qpsolvers.solve_qp(**generic_problem(reference_solver, load),
                                       solver='clarabel')
            reference.append(reference_solver.cost(x))
        rows = []
        failures = {}
        for mode, warm_up in (('dual_newton', DEFAULT_WARM_UP_LOADS), ('dual_newton', 0),
                              ('proxqp', 0)):
            solver = MuscleAllocator(model, 'full', solver=mode)
            solver.warm_up(warm_up)
            times, costs, excess = [], [], []
            for load in loads:
                start = time.perf_counter()
                result = solver.allocate(load[:3], load[3:])
                times.append(time.perf_counter() - start)
                costs.append(result.cost)
                excess.append(result.residual - result.tolerance)
            label = ('allocator, proxsuite only' if mode == 'proxqp' else
                     f'allocator (as the node: {warm_up} warm-up loads)' if warm_up else
                     'allocator, no warm-up')
            rows.append((label, times, costs, excess))
        for generic in GENERIC:
            times, costs, excess = [], [], []
            for load in loads:
                problem = generic_problem(reference_solver, load)
                start = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter('ignore')
                    x = qpsolvers.solve_qp(**problem, solver=generic,
                                           **SOLVER_OPTIONS.get(generic, {}))
                times.append(time.perf_counter() - start)
                if x is None or times[-1] >= 2.0:
                    failures[generic] = failures.get(generic, 0) + 1
                    costs.append(np.nan)
                    excess.append(np.nan)
                    continue
                costs.append(reference_solver.cost(x))
                excess.append(reference_solver.residual(x, load)
                              - reference_solver.band_width(load))
            rows.append((f'qpsolvers.solve_qp({generic})', times, costs, excess))
        fastest_generic = min(stats(r[1])[0] for r in rows[2:])
        if failures:
            print(f'  failed or timed-out generic calls: {failures}')
        print(f'{"method":38s} {"median ms":>10s} {"p99 ms":>8s} {"x faster":>9s} '
              f'{"max |dJ|/J":>11s} {"max band excess N m":>20s}')
        for label, times, costs, excess in rows:
            median, p99 = stats(times)
            relative = np.nanmax(np.abs(np.array(costs) - reference) / np.array(reference))
            print(f'{label:38s} {median:10.3f} {p99:8.2f} {fastest_generic / median:8.1f}x '
                  f'{relative:11.2e} {np.nanmax(excess):20.2e}')
    print('\nMVC sweep (8 horizontal directions + 2 twists):')
    for method in ('exact', 'stepping'):
        start = time.perf_counter()
        for variant in ('full', 't1c7'):
            solver = MuscleAllocator(model, variant)
            for direction in MVC_DIRECTIONS:
                solver.mvc(direction, method)
        print(f'  {method:8s}: {time.perf_counter() - start:6.2f} s for both variants')
    print('\nLoads beyond strength (flexion direction; answer = INFEASIBLE with the largest '
          'feasible scale and its activations). Baseline: the proxsuite-first route (the '
          "allocator's solver='proxqp' mode: proxsuite, then clarabel, then the LP), run up to "
          '1e4 N (at 1e6 N it took 67 s):')
    print(f'{"load N":>10s} {"status":>11s} {"scale x load N":>15s} {"answer ms":>10s} '
          f'{"baseline ms":>12s}')
    solver = MuscleAllocator(model, 'full')
    unit = solver.unit_direction('flexion')
    limit = solver.mvc('flexion')[0]
    baseline = MuscleAllocator(model, 'full', solver='proxqp')
    for magnitude in (1.2 * limit, 10 * limit, 1e4, 1e6, 1e30, 1e155, 1e200):
        start = time.perf_counter()
        answer = solver.allocate(unit[:3] * magnitude, unit[3:])
        elapsed = time.perf_counter() - start
        slow = ''
        if magnitude <= 1e4:
            start = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter('ignore')
                baseline.allocate(unit[:3] * magnitude, unit[3:])
            slow = f'{1e3 * (time.perf_counter() - start):12.1f}'
        print(f'{magnitude:10.3g} {answer.status:>11s} {answer.feasible_scale * magnitude:15.2f} '
              f'{1e3 * elapsed:10.1f} {slow:>12s}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
