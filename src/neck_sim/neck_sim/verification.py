"""
Passive verification against Panjabi et al. 2001 (de Bruijn et al. 2016, Figs. 2-4).

Protocol: gravity off and muscles removed (the in vitro ligamentous spine), T1 fixed, a pure
moment on the skull stepped 0.33, 0.66, 1.0 N m and back to 0 in each of the six directions;
every joint's rotation in the loading direction is read at the end of each hold. Compared with
Panjabi 2001 (Spine 26:2692) at 1 N m: per level, flexion+extension, left+right lateral
bending and left+right axial rotation totals with their SD (neck_sim/data/validation).

Usage: python -m neck_sim.verification [--out DIR] [--hold S]
"""

import argparse
import csv
import pathlib
import sys

from neck_sim.passive import JOINTS, PANJABI_LEVEL, read_panjabi
from neck_sim.simulation import ModelOptions, NeckModel, NeckSimulation
import numpy as np

LEVELS = [0.33, 0.66, 1.0, 0.0]  # [N m]
# direction: (moment axis in the world frame, sign, rotation axis index in rx, ry, rz)
DIRECTIONS = {
    'flexion': (np.array([0.0, 1.0, 0.0]), 1, 1),
    'extension': (np.array([0.0, -1.0, 0.0]), -1, 1),
    'lateral_bending_right': (np.array([1.0, 0.0, 0.0]), 1, 0),
    'lateral_bending_left': (np.array([-1.0, 0.0, 0.0]), -1, 0),
    'axial_rotation_left': (np.array([0.0, 0.0, 1.0]), 1, 2),
    'axial_rotation_right': (np.array([0.0, 0.0, -1.0]), -1, 2),
}
TOTALS = {'flexion+extension': ('flexion', 'extension'),
          'lateral_bending_left+right': ('lateral_bending_right', 'lateral_bending_left'),
          'axial_rotation_left+right': ('axial_rotation_left', 'axial_rotation_right')}


def run_protocol(neck_model=None, hold=3.0, progress=None):
    """
    Return {direction: array (4 levels, 8 joints)} of rotations [deg] in the loading direction.

    hold: seconds of simulated time per load level. Quasi-static: the softest joint (C2-C1
    in axial rotation, about 2 N m/rad against 1.5 N m s/rad of Table 1 damping) has a time
    constant of about 0.75 s, so 3 s holds settle it to within 2 %.
    """
    neck_model = neck_model or NeckModel(ModelOptions())
    neck_model.model.opt.gravity[:] = 0.0
    results = {}
    for index, (direction, (axis, sign, rotation_axis)) in enumerate(DIRECTIONS.items()):
        sim = NeckSimulation(neck_model)
        sim.muscles_enabled = False
        rows = []
        for level in LEVELS:
            sim.external_moment = level * axis
            sim.run(hold)
            rows.append(sign * np.degrees(sim.joint_rotations()[:, rotation_axis]))
        results[direction] = np.array(rows)
        if progress:
            progress(f'[{index + 1}/{len(DIRECTIONS)}] {direction}: 1 N m rotations (deg) '
                     + ' '.join(f'{v:.1f}' for v in results[direction][2]))
    return results


def compare(results, panjabi=None):
    """Return comparison rows at 1 N m: joint, motion, model total, mean, SD, within 1 SD."""
    panjabi = panjabi or read_panjabi()
    rows = []
    for joint_index, joint in enumerate(JOINTS):
        if joint == 'T1_C7':
            continue  # not tested by Panjabi
        level = PANJABI_LEVEL[joint]
        for motion, (first, second) in TOTALS.items():
            model = results[first][2, joint_index] + results[second][2, joint_index]
            mean, sd = panjabi[(level, motion)]
            rows.append({'joint': joint, 'panjabi_level': level, 'motion': motion,
                         'model_deg': model, 'first_deg': results[first][2, joint_index],
                         'second_deg': results[second][2, joint_index],
                         'panjabi_mean_deg': mean, 'panjabi_sd_deg': sd,
                         'within_1sd': abs(model - mean) <= sd})
    return rows


def write_report(results, rows, out_dir):
    """Write panjabi_comparison.csv, panjabi_rotations.csv and one plot per motion."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / 'panjabi_comparison.csv', 'w', newline='') as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]), lineterminator='\n')
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (f'{v:.3f}' if isinstance(v, float) else v)
                             for k, v in row.items()})
    with open(out / 'panjabi_rotations.csv', 'w', newline='') as handle:
        writer = csv.writer(handle, lineterminator='\n')
        writer.writerow(['direction', 'moment_Nm'] + [f'{j}_deg' for j in JOINTS])
        for direction, table in results.items():
            for level, values in zip(LEVELS, table):
                writer.writerow([direction, level] + [f'{v:.4f}' for v in values])
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot
    for motion, (first, second) in TOTALS.items():
        selected = [r for r in rows if r['motion'] == motion]
        figure, axes = pyplot.subplots(1, 2, figsize=(11, 4))
        x = np.arange(len(selected))
        axes[0].bar(x - 0.2, [r['model_deg'] for r in selected], 0.4, label='model')
        axes[0].bar(x + 0.2, [r['panjabi_mean_deg'] for r in selected], 0.4,
                    yerr=[r['panjabi_sd_deg'] for r in selected], capsize=3,
                    label='Panjabi 2001 (mean, SD)')
        axes[0].set_xticks(x, [r['panjabi_level'] for r in selected])
        axes[0].set_ylabel(f'{motion} at 1 N m (deg)')
        axes[0].legend()
        for joint_index, joint in enumerate(JOINTS):
            curve = np.concatenate([[0.0], results[first][:, joint_index]])
            axes[1].plot([0.0] + LEVELS, curve, marker='o', label=joint)
            curve = np.concatenate([[0.0], -results[second][:, joint_index]])
            axes[1].plot([0.0] + [-v for v in LEVELS], curve, marker='o',
                         color=axes[1].lines[-1].get_color())
        axes[1].set_xlabel(f'moment (N m): + {first}, - {second}')
        axes[1].set_ylabel('joint rotation (deg)')
        axes[1].legend(fontsize=7, ncol=2)
        figure.tight_layout()
        figure.savefig(out / f'panjabi_{motion.replace("+", "_")}.png', dpi=110)
        pyplot.close(figure)


def main(argv=None):
    """Run the protocol, print the table and the count within one SD, write the report."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--out', default='reports/panjabi')
    parser.add_argument('--hold', type=float, default=3.0, help='seconds per load level')
    args = parser.parse_args(argv)
    results = run_protocol(hold=args.hold, progress=print)
    rows = compare(results)
    print(f'{"joint":8s} {"motion":28s} {"model":>7s} {"Panjabi":>13s}  within 1 SD')
    for row in rows:
        print(f'{row["joint"]:8s} {row["motion"]:28s} {row["model_deg"]:7.2f} '
              f'{row["panjabi_mean_deg"]:6.1f} ({row["panjabi_sd_deg"]:.1f})  '
              f'{"yes" if row["within_1sd"] else "NO"}')
    inside = sum(r['within_1sd'] for r in rows)
    print(f'within one SD at 1 N m: {inside} of {len(rows)}')
    write_report(results, rows, args.out)
    print(f'report: {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
