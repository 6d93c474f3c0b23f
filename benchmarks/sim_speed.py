"""
Benchmark: speed and accuracy of the dynamic neck at the chosen timestep vs the original's.

Runs, in one process on one core, the full model (258 muscles all active at 20 %, passive
spine, gravity) in the isometric protocol of de Bruijn et al. 2016 section 7 (skull welded
at the head COG, 1 s to settle) with:
  * the project's setting: implicitfast, dt = 1e-3 s (the default), with the stiff passive
    laws and the muscles' force-velocity damping integrated implicitly;
  * a finer (5e-4 s) and a coarser (2e-3 s) step of the same scheme;
  * the reference: RK4 at dt = 2e-5 s, the original MADYMO model's integrator settings.
It prints simulated seconds per wall-clock second for each (and the ratio to the reference),
and the steady-state isometric head load of each next to the reference's (target: within 1 %).
The free (unfixed) model's speed at the default setting is printed too.

Usage: python benchmarks/sim_speed.py [--duration S] [--activation X]
"""

import argparse
import os
import sys
import time

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from neck_sim.simulation import ModelOptions, NeckModel, NeckSimulation  # noqa: E402, I100
import numpy as np  # noqa: E402, I201

CASES = [('implicitfast dt=5e-4', 5e-4, 'implicitfast'),
         ('implicitfast dt=1e-3 (default)', 1e-3, 'implicitfast'),
         ('implicitfast dt=2e-3', 2e-3, 'implicitfast'),
         ('RK4 dt=2e-5 (original settings)', 2e-5, 'RK4')]


def run_case(timestep, integrator, duration, activation, fixed=True):
    """Return (simulated s per wall s, head force [N], head moment [N m])."""
    sim = NeckSimulation(NeckModel(ModelOptions(timestep=timestep, integrator=integrator)))
    sim.set_activation(np.full(258, activation))
    sim.set_fixture(fixed)
    steps = int(round(duration / timestep))
    chunk = max(1, steps // 10)
    start = time.perf_counter()
    done = 0
    while done < steps:
        count = min(chunk, steps - done)
        sim.step(count)
        done += count
        print(f'\r  {done / steps:4.0%}', end='', file=sys.stderr, flush=True)
    wall = time.perf_counter() - start
    print('\r', end='', file=sys.stderr)
    force, moment = sim.fixture_wrench()
    return duration / wall, force, moment


def main(argv=None):
    """Run every case and print the comparison table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=1.0, help='simulated seconds')
    parser.add_argument('--activation', type=float, default=0.2)
    args = parser.parse_args(argv)
    print(f'isometric, all 258 muscles at {args.activation:.0%}, {args.duration:g} s simulated')
    results = []
    for label, timestep, integrator in CASES:
        print(f'running {label} ...', file=sys.stderr)
        results.append((label,) + run_case(timestep, integrator, args.duration,
                                           args.activation))
    reference = results[-1]
    print(f'{"setting":34s} {"sim s / wall s":>14s} {"vs ref":>8s} '
          f'{"|F| (N)":>9s} {"|M| (N m)":>10s} {"dF/|F|":>8s} {"dM/|M|":>8s}')
    for label, speed, force, moment in results:
        d_force = np.linalg.norm(force - reference[2]) / np.linalg.norm(reference[2])
        d_moment = np.linalg.norm(moment - reference[3]) / np.linalg.norm(reference[3])
        print(f'{label:34s} {speed:14.3f} {speed / reference[1]:7.1f}x '
              f'{np.linalg.norm(force):9.2f} {np.linalg.norm(moment):10.3f} '
              f'{d_force:8.2%} {d_moment:8.2%}')
    for label, speed, force, moment in results:
        print(f'  {label}: F = {np.round(force, 3).tolist()} N, '
              f'M = {np.round(moment, 4).tolist()} N m')
    speed, _, _ = run_case(1e-3, 'implicitfast', args.duration, args.activation, fixed=False)
    print(f'free head, implicitfast dt=1e-3: {speed:.3f} simulated s per wall s')
    print_step_costs(args.activation)
    return 0


def print_step_costs(activation, steps=200, rounds=7):
    """
    Print the cost of one step at the default setting beside MuJoCo's bare step.

    bare (as compiled): mj_step of the same compiled model with no project forces and the
    damping it was compiled with. project: NeckSimulation.step (forces, the implicit update,
    checks) with the project's dense implicit solve (ModelOptions.implicit_solve='dense');
    mujoco solve: the same step with the per-step damping written into the model for
    MuJoCo's implicitfast (the baseline: the same physics to rounding). The three run
    interleaved, `rounds` times `steps` steps each, and the medians are printed: the
    machine's drift hits all three alike.
    """
    import mujoco

    def started(solve):
        sim = NeckSimulation(NeckModel(ModelOptions(implicit_solve=solve)))
        sim.set_activation(np.full(258, activation))
        sim.set_fixture(True)
        sim.step(200)  # out of the start transient
        return sim

    project, baseline = started('dense'), started('mujoco')
    compiled = NeckModel(ModelOptions())
    bare_data = mujoco.MjData(compiled.model)
    bare_data.eq_active[compiled.fixture_id] = 1

    def bare():
        mujoco.mj_step(compiled.model, bare_data)

    def timed(function):
        start = time.perf_counter()
        for _ in range(steps):
            function()
        return (time.perf_counter() - start) / steps

    costs = np.array([[timed(bare), timed(project.step), timed(baseline.step)]
                      for _ in range(rounds)])
    ratios = np.median(costs[:, 1:] / costs[:, :1], axis=0)
    as_compiled, dense, mujoco_solve = 1e6 * np.median(costs, axis=0)
    print(f'step cost at dt=1e-3 (median of {rounds} interleaved rounds of {steps} steps): '
          f'bare as compiled {as_compiled:.0f} us, project {dense:.0f} us, project with '
          f"MuJoCo's implicit solve {mujoco_solve:.0f} us")
    print(f'project / bare as compiled = {ratios[0]:.2f} (target <= 2); with '
          f"MuJoCo's implicit solve {ratios[1]:.2f}")


if __name__ == '__main__':
    sys.exit(main())
