"""
Static vs dynamic verification in one process (de Bruijn et al. 2016, section 7).

The isometric task of the validation graph without ROS: the allocator's activations for each
protocol step, held constant in the dynamic model with the skull held at the head COG,
the fixture load sampled at the simulator's publish rate (100 Hz of simulated time), the
steady state and the deviation decided by the validator's own code
(neck_bringup.validation: SteadyStateDetector, static_model_load, compare). As in the graph,
the protocol starts with `settle` seconds under the allocator's answer to a zero head load
and the steps follow each other without a reset.

Fixtures: 'rigid' (the paper's: the skull welded in all six directions; the fixture then
takes the spine's compression as well) or 'vertical_free' (the skull welded to a carriage
that slides freely along z, so that, as in the static model, the spine carries the
muscles' compression and the head load has no vertical part). Each step also reports the
number of buckling modes of the held neck at neutral under the step's activations
(neck_sim.stability).

Writes --out (default docs/verification/static_dynamic): report.md, deviation.csv (the full
6-D static and dynamic wrenches per step), wrench_over_time.png (fixture load per step),
joint_rotations.png (the 24 lower-joint and upper-joint rotations at steady state) and
prints a progress line per step.

Usage: python -m neck_bringup.static_dynamic [--protocol FILE] [--static-model paper|atlas]
       [--fixture rigid|vertical_free] [--out DIR]
"""

import argparse
import csv
import os
import pathlib
import sys
import time

from neck_bringup import validation
from neck_bringup.experiment import load_protocol, ProtocolError
import numpy as np

# The repository (protocols in, reports out): NECK_REPO (ros2_ws/env.sh sets it) first, as
# the installed package lives in ros2_ws/install; else the source tree this file is in.
REPO = pathlib.Path(os.environ.get('NECK_REPO') or pathlib.Path(__file__).resolve().parents[3])
SAMPLE_PERIOD = 0.01  # [s] of simulated time: the simulator's publish_rate of 100 Hz
AXES = ('Fx', 'Fy', 'Fz', 'Mx', 'My', 'Mz')


def run_protocol(protocol, static_model, variant=None, progress=print, fixture='rigid',
                 neck_model=None, tolerance=0.01, caps=None):
    """
    Play `protocol` in the dynamic model; return (results, traces).

    results: one dict per step (label, requested, static, dynamic 6-vectors [N, N m],
    comparison figures, neutral (the fixture load if the neck stayed neutral:
    neck_sim.stability.neutral_fixture_load) and its deviation, settled, settling_time [s],
    rotations (8, 3) [deg], skull motion [mm, deg], unstable_modes and softest_dof at
    neutral, slowest_relaxation_s and slowest_dof of the held neck at the hold's end);
    fixture: 'rigid' or 'vertical_free' (see the module docstring); neck_model: a
    NeckModel built with that fixture (default: the shipped model); tolerance: the
    allocator's band (fraction of |M_des| per equilibrium row, the paper's 1 % by default);
    caps: the allocator's activation caps by muscle group ({'scapular': 0.0}: a study; none
    by default, as the graph's allocator); traces: {label: (times [s], loads (n, 6))} over
    each whole hold.
    """
    from neck_muscle_allocator.allocator import DEFAULT_WARM_UP_LOADS, MuscleAllocator
    from neck_sim.simulation import ModelOptions, NeckModel, NeckSimulation
    from neck_sim.stability import held_relaxation, held_stability, neutral_fixture_load
    allocator = MuscleAllocator(static_model, variant or protocol.variant, tolerance=tolerance,
                                caps=caps)
    # Warmed up as the allocator node's (its default warm_up_loads): the strength envelope
    # then knows the protocol's MVC steps are at the limit, as the node does.
    allocator.warm_up(DEFAULT_WARM_UP_LOADS)
    # The MVC of each direction from an allocator of its own, as the allocator node's MVC
    # service has: at a load on the strength limit the QP's answer depends on the solver's
    # warm start, so the load allocator must see the graph's sequence of loads only.
    limits = MuscleAllocator(static_model, variant or protocol.variant, tolerance=tolerance,
                             caps=caps)
    neck = neck_model or NeckModel(ModelOptions(fixture=fixture))
    sim = NeckSimulation(neck)
    sim.set_fixture(True)
    steps_per_sample = int(round(SAMPLE_PERIOD / neck.model.opt.timestep))
    start_position = sim.data.site_xpos[neck.head_cog_site].copy()
    start_rotation = sim.data.xmat[neck.skull_id].reshape(3, 3).copy()
    # As the experiment node: the settle phase holds the allocator's answer to a zero head
    # load (the activations that carry the head's weight), not zero activation. A held neck
    # with buckling modes can settle into another equilibrium from another start.
    sim.set_activation(allocator.allocate(np.zeros(3), np.zeros(3)).activation)
    sim.run(protocol.settle)
    mvc = {}
    results, traces = [], {}
    for number, step in enumerate(protocol.steps, start=1):
        if step.direction:
            if step.direction not in mvc:
                mvc[step.direction] = limits.mvc(step.direction)[0]
            requested = allocator.unit_direction(step.direction) * step.fraction * mvc[
                step.direction]
        else:
            requested = np.asarray(step.load, dtype=float)
        answer = allocator.allocate(requested[:3], requested[3:])
        stability = held_stability(neck, answer.activation, fixture)
        sim.set_activation(answer.activation)
        static = validation.static_model_load(requested, answer.feasible_scale)
        detector = validation.SteadyStateDetector()
        detector.restart(sim.time)
        end = sim.time + step.hold
        times, loads, settled = [], [], None
        while sim.time < end - 1e-9:
            sim.step(steps_per_sample)
            force, moment = sim.fixture_wrench()
            load = np.concatenate([force, moment])
            times.append(sim.time)
            loads.append(load)
            outcome = detector.add(sim.time, load)
            if outcome is not None and settled is None:
                settled = outcome
        if settled is None:  # the hold ended before the detector decided
            window = np.mean(loads[-10:], axis=0)
            settled = validation.SettledLoad(False, sim.time, step.hold, window)
        figures = validation.compare(requested, static, settled.load)
        neutral = neutral_fixture_load(neck, answer.activation, fixture)
        relaxation = held_relaxation(neck, answer.activation, sim.data.qpos.copy(), fixture)
        relative = start_rotation.T @ sim.data.xmat[neck.skull_id].reshape(3, 3)
        results.append({
            'label': step.label, 'requested': requested, 'static': static,
            'dynamic': settled.load, 'figures': figures, 'settled': settled.settled,
            'neutral': neutral,
            'neutral_deviation': validation.compare(requested, static,
                                                    neutral)['relative_deviation'],
            'settling_time': settled.settling_time, 'status': answer.status,
            'unstable_modes': stability.unstable_modes, 'softest_dof': stability.softest_dof,
            'slowest_relaxation_s': (float(relaxation.times[0]) if relaxation.times.size
                                     else float('nan')),
            'slowest_dof': relaxation.slowest_dof,
            'rotations': np.degrees(sim.joint_rotations()),
            'skull_mm': 1e3 * np.linalg.norm(sim.data.site_xpos[neck.head_cog_site]
                                             - start_position),
            'skull_deg': np.degrees(np.arccos(np.clip((np.trace(relative) - 1) / 2, -1, 1)))})
        traces[step.label] = (np.array(times), np.array(loads))
        if progress:
            progress(f'[{number}/{len(protocol.steps)}] {step.label}: deviation '
                     f'{100 * figures["relative_deviation"]:.1f} %, Fz on the fixture '
                     f'{settled.load[2]:.0f} N, {stability.unstable_modes} unstable modes',
                     flush=True)
    return results, traces


def write_report(results, traces, out, title, static_model_name, fixture='rigid',
                 load_map=None):
    """
    Write report.md, deviation.csv and the plots of one run into `out`.

    load_map: the static model's N (rows x 6); with it the report adds the joint-moment
    deviation |N (w_dynamic - w_static)| / |N w_static| of each step.
    """
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / 'deviation.csv', 'w', newline='') as handle:
        writer = csv.writer(handle, lineterminator='\n')
        writer.writerow(['label', 'settled', 'settling_time_s', 'relative_deviation']
                        + [f'requested_{a}' for a in AXES] + [f'static_{a}' for a in AXES]
                        + [f'dynamic_{a}' for a in AXES]
                        + ['skull_mm', 'skull_deg', 'unstable_modes',
                           'slowest_relaxation_s', 'neutral_deviation']
                        + [f'neutral_{a}' for a in AXES])
        for r in results:
            writer.writerow([r['label'], int(r['settled']), f'{r["settling_time"]:.3f}',
                             f'{r["figures"]["relative_deviation"]:.5f}']
                            + [f'{v:.4f}' for v in np.concatenate(
                                [r['requested'], r['static'], r['dynamic']])]
                            + [f'{r["skull_mm"]:.5f}', f'{r["skull_deg"]:.5f}',
                               r['unstable_modes'], f'{r["slowest_relaxation_s"]:.3f}',
                               f'{r["neutral_deviation"]:.5f}']
                            + [f'{v:.4f}' for v in r['neutral']])
    deviations = np.array([r['figures']['relative_deviation'] for r in results])
    neutral = np.array([r['neutral_deviation'] for r in results])
    lines = [f'# {title}', '',
             f'Static model: {static_model_name}. Fixture: {fixture}. Generated by `python -m '
             f'neck_bringup.static_dynamic --static-model {static_model_name} --fixture '
             f"{fixture}`: the validation graph's isometric task in one process (same "
             'steady-state and deviation code as the validator node).', '',
             f'Largest deviation: {100 * np.nanmax(deviations):.1f} %', '',
             f'Mean deviation: {100 * np.nanmean(deviations):.1f} %', '',
             'If the neck stayed neutral (the dynamic equations at neutral, no deformation): '
             f'largest deviation {100 * np.nanmax(neutral):.1f} %, mean '
             f'{100 * np.nanmean(neutral):.1f} %.', '',
             '| step | static along request | dynamic along request | deviation | '
             'at neutral | joint-moment deviation | fixture Fz (N) | residual moment (N m) | '
             'unstable modes at neutral | settled (s) | slowest relaxation (s) | '
             'skull motion |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in results:
        requested = r['requested']
        unit = requested / np.linalg.norm(requested)
        residual = np.linalg.norm(r['dynamic'][3:] - r['static'][3:])
        softest = r['softest_dof']
        joint = (f'{100 * joint_moment_deviation(load_map, r["static"], r["dynamic"]):.1f} %'
                 if load_map is not None else '')
        lines.append(
            f'| {r["label"]} | {unit @ r["static"]:.1f} | {unit @ r["dynamic"]:.1f} | '
            f'{100 * r["figures"]["relative_deviation"]:.1f} % | '
            f'{100 * r["neutral_deviation"]:.1f} % | {joint} | '
            f'{r["dynamic"][2]:.0f} | {residual:.2f} | {r["unstable_modes"]}'
            f'{f" ({softest})" if r["unstable_modes"] else ""} | '
            f'{"yes" if r["settled"] else "no"} '
            f'({r["settling_time"]:.2f}) | {r["slowest_relaxation_s"]:.2f} '
            f'({r["slowest_dof"]}) | {r["skull_mm"]:.4f} mm, {r["skull_deg"]:.4f} deg |')
    lines += ['', 'Along the request: forces in N, axial rotation in N m. At neutral: the '
              'deviation of the load the head would put on the fixture if the neck did not '
              "deform, from the dynamic model's rotational equations at the neutral posture "
              "under the step's activations, balanced by the fixture in the least-squares "
              'sense (neck_sim.stability.neutral_fixture_load): what the two models disagree '
              'on before any deformation; the rest of the deviation is what the deformation '
              'adds. The fixture Fz is the '
              "vertical force the held skull puts on the fixture, which the static model's "
              'equations do not contain; the residual moment is |M_dynamic - M_static|. The '
              'joint-moment deviation compares the joint moments the two head loads impose, '
              '|N (w_dynamic - w_static)| / |N w_static|, the quantity Eqs. 8-9 control: a '
              'vertical head force and a sagittal force-moment pair give nearly the same joint '
              'moments (N is nearly singular there), so the along-request force of a welded '
              'head is set by how the fixture and the spine share the compression. Unstable '
              "modes: negative eigenvalues of the held neck's stiffness at neutral under the "
              "step's activations (neck_sim.stability), with the DOF that dominates the "
              'softest mode. Slowest relaxation: the longest time constant of the held neck '
              "at the hold's end (K v = lambda C v on the motions the fixture allows, "
              'neck_sim.stability.held_relaxation), with the DOF that dominates it: a step '
              'whose slowest mode takes longer than the hold can still be creeping when the '
              'hold ends.', '',
              '![fixture load over time](wrench_over_time.png)', '',
              '![joint rotations at steady state](joint_rotations.png)', '']
    (out / 'report.md').write_text('\n'.join(lines))
    _plots(results, traces, out)
    return float(np.nanmax(deviations)), float(np.nanmean(deviations))


def joint_moment_deviation(load_map, static, dynamic):
    """Return |N (dynamic - static)| / |N static| for head loads [N, N m] (6-vectors)."""
    along = np.linalg.norm(load_map @ static)
    return float(np.linalg.norm(load_map @ (dynamic - static)) / along) if along > 0 else 0.0


def _plots(results, traces, out):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    count = len(results)
    cols = 4
    rows = -(-count // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.8 * rows), squeeze=False)
    for ax, r in zip(axes.flat, results):
        times, loads = traces[r['label']]
        unit = r['requested'] / np.linalg.norm(r['requested'])
        ax.plot(times - times[0], loads @ unit, label='dynamic, along request')
        ax.axhline(unit @ r['static'], color='k', ls='--', lw=1, label='static model')
        peak = max(abs(unit @ r['static']), float(np.abs(loads @ unit).max()))
        ax.set_ylim(bottom=0.0, top=1.3 * peak)
        ax.set_title(r['label'], fontsize=9)
        ax.set_xlabel('time in step (s)', fontsize=8)
        ax.set_ylabel('along request (N or N m)', fontsize=8)
        ax.tick_params(labelsize=7)
        vertical = ax.twinx()
        vertical.plot(times - times[0], loads[:, 2], color='tab:orange', alpha=0.7)
        vertical.set_ylabel('fixture Fz (N, orange)', fontsize=8)
        vertical.tick_params(labelsize=7)
    for ax in list(axes.flat)[count:]:
        ax.axis('off')
    axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / 'wrench_over_time.png', dpi=90)
    plt.close(fig)
    rotations = np.array([r['rotations'] for r in results])  # (steps, 8, 3)
    fig, axes = plt.subplots(1, 3, figsize=(15, 0.35 * count + 2), sharey=True)
    joints = ['T1-C7', 'C7-C6', 'C6-C5', 'C5-C4', 'C4-C3', 'C3-C2', 'C2-C1', 'C1-C0']
    limit = max(1.0, float(np.abs(rotations).max()))
    for a, (ax, name) in enumerate(zip(axes, ('lateral bending (rx)', 'flexion (ry)',
                                              'axial rotation (rz)'))):
        image = ax.imshow(rotations[:, :, a], cmap='coolwarm', vmin=-limit, vmax=limit,
                          aspect='auto')
        ax.set_xticks(range(8), joints, rotation=60, fontsize=8)
        ax.set_title(name, fontsize=9)
    axes[0].set_yticks(range(count), [r['label'] for r in results], fontsize=8)
    fig.colorbar(image, ax=axes, label='rotation at steady state (deg)')
    fig.savefig(out / 'joint_rotations.png', dpi=90, bbox_inches='tight')
    plt.close(fig)


def default_report_folder(static_model_name, fixture):
    """Return the shipped report folder of a static model and fixture (one per pair)."""
    name = 'static_dynamic' + ('_vertical_free' if fixture == 'vertical_free' else '')
    name += '_atlas' if static_model_name == 'atlas' else ''
    return REPO / 'docs' / 'verification' / name


def main(argv=None):
    """Run the protocol in process and write the report."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--protocol', default=str(REPO / 'config/protocols/paper.yaml'))
    parser.add_argument('--static-model', default='paper', choices=['paper', 'atlas'])
    parser.add_argument('--fixture', default='rigid', choices=['rigid', 'vertical_free'])
    parser.add_argument('--out', help='report folder (default: the shipped one of this static '
                        'model and fixture, docs/verification/static_dynamic[_vertical_free]'
                        '[_atlas])')
    parser.add_argument('--caps', nargs='*', default=[], metavar='GROUP:CAP',
                        help='activation caps by muscle group, e.g. scapular:0 (a study; '
                        'with caps, --out is required: the shipped reports have none)')
    args = parser.parse_args(argv)
    if args.caps and not args.out:
        parser.error('--caps needs --out (the shipped reports are without caps)')
    args.out = args.out or str(default_report_folder(args.static_model, args.fixture))
    from neck_muscle_allocator.allocator import AllocatorInputError, parse_caps
    from neck_muscle_allocator.static_model import (STATIC_MODEL_FILES, StaticModel,
                                                    StaticModelError)
    try:
        caps = parse_caps(args.caps)
        protocol = load_protocol(args.protocol)
        static_model = StaticModel.load(STATIC_MODEL_FILES[args.static_model])
        started = time.monotonic()
        # Unknown groups or bad caps are refused by the allocators run_protocol builds
        # first, before the simulation starts.
        results, traces = run_protocol(protocol, static_model, fixture=args.fixture,
                                       caps=caps or None)
    except (ProtocolError, StaticModelError, AllocatorInputError) as error:
        print(f'static_dynamic: {error}', file=sys.stderr)
        return 2
    title = f'Static vs dynamic: {protocol.name}' + (
        f' (caps {", ".join(f"{g}:{c:g}" for g, c in caps.items())})' if caps else '')
    largest, mean = write_report(results, traces, args.out, title, args.static_model,
                                 args.fixture, static_model.load_map)
    print(f'largest deviation {100 * largest:.1f} %, mean {100 * mean:.1f} % '
          f'({time.monotonic() - started:.0f} s); report: {args.out}/report.md')
    return 0


if __name__ == '__main__':
    sys.exit(main())
