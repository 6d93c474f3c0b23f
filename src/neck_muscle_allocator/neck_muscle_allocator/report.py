"""
Static-model report: MVC table and envelope, activation patterns, moment arms, ICRs.

Writes into --out (default docs/static_model): report.md, mvc.csv, envelope.csv,
moment_arms.csv, and the plots strength_polar.png (72-direction envelope of both variants
against Table 6 / Fig. 5 of de Bruijn et al. 2016: the experimental head forces of
mvc_head_force.csv and the T1-C7 moments of mvc_moment_t1c7.csv through 0.15 m) and
activation_patterns.png (group activations at MVC and 50 % MVC per direction, Fig. 6).

Usage: python -m neck_muscle_allocator.report [--out DIR]
"""

import argparse
import csv
import pathlib
import sys

from neck_muscle_allocator.allocator import MuscleAllocator, MVC_DIRECTIONS
from neck_muscle_allocator.static_model import STATIC_MODEL_FILES, StaticModel
import numpy as np

T1C7_ARM = 0.15  # [m] de Bruijn et al. 2016: moments at T1-C7 compared via 0.15 m
PATTERN_GROUPS = ['sternocleidomastoid', 'levator_scapulae', 'trapezius', 'splenius_capitis',
                  'semispinalis_capitis', 'semispinalis_cervicis', 'multifidus_cervicis',
                  'sternohyoid']
HORIZONTAL = [d for d in MVC_DIRECTIONS if not d.startswith('axial')]
ACKLAND_SEGMENT = {  # Ackland 2011 (muscle, segment) -> this model's segment (left side)
    ('trapezius', 'upper'): ['trapezius_occipital'],
    ('trapezius', 'middle'): ['trapezius_nuchal_c5'],
    ('trapezius', 'inferior'): ['trapezius_c7'],
    ('sternocleidomastoid', 'all'): ['sternocleidomastoid_sternal',
                                     'sternocleidomastoid_cleidomastoid',
                                     'sternocleidomastoid_cleidooccipital'],
    ('rectus_capitis_posterior', 'major'): ['rectus_capitis_posterior_major_all'],
    ('rectus_capitis_posterior', 'minor'): ['rectus_capitis_posterior_minor_all'],
    ('obliquus_capitis', 'superior'): ['obliquus_capitis_superior_all'],
}
JOINT_OF = {'C1-C0': 'C1_skull', 'C2-C1': 'C2_C1', 'C3-C2': 'C3_C2', 'C4-C3': 'C4_C3',
            'C5-C4': 'C5_C4', 'C6-C5': 'C6_C5', 'C7-C6': 'C7_C6'}


def experimental(validation_dir):
    """Return {direction: [(study, mean N, sd N)]} of head-force MVC (moments / 0.15 m)."""
    data = {}
    with open(validation_dir / 'mvc_head_force.csv', newline='') as handle:
        for row in csv.DictReader(handle):
            data.setdefault(row['direction'], []).append(
                (row['study'], float(row['mean_N']), float(row['sd_N'])))
    with open(validation_dir / 'mvc_moment_t1c7.csv', newline='') as handle:
        for row in csv.DictReader(handle):
            direction = row['direction']
            if direction.startswith('axial'):
                value, sd = float(row['mean_Nm']), float(row['sd_Nm'])
            else:
                value, sd = float(row['mean_Nm']) / T1C7_ARM, float(row['sd_Nm']) / T1C7_ARM
            data.setdefault(direction, []).append((row['study'] + ' (moment)', value, sd))
    return data


def group_activation(model, activation, group):
    """Return the PCSA-weighted mean activation of a muscle group (both sides)."""
    mask = np.array(model.muscle_groups) == group
    return float(activation[mask] @ model.pcsa[mask] / model.pcsa[mask].sum())


def side_activation(model, activation, group, side):
    """Return the PCSA-weighted mean activation of one side ('_r' or '_l') of a group."""
    mask = (np.array(model.muscle_groups) == group) & np.array(
        [n.endswith(side) for n in model.muscle_names])
    return float(activation[mask] @ model.pcsa[mask] / model.pcsa[mask].sum())


def ackland_comparison(validation_dir, segment_index, pcsa, arm):
    """
    Return the Ackland 2011 rows with a model moment arm: dicts as moment_arm_rows gives.

    segment_index: {segment name: index}; pcsa: (n,) [m^2] for the PCSA-weighted mean over
    the segments Ackland lumps; arm(indices, joint, axis): the model's moment arms [m] of
    those segments about Ackland's joint ('C4-C3', ...) and axis ('rx' lateral bending, 'ry'
    flexion-extension), or None where the model has no such joint. Rows of segments the
    model lacks, without an SD, or at a joint none of the model's segments for the row spans
    (zero moment arm by construction), are left out.
    """
    rows = []
    with open(validation_dir / 'moment_arms_ackland2011.csv', newline='') as handle:
        for row in csv.DictReader(handle):
            key = (row['muscle'], row['segment'])
            names = ACKLAND_SEGMENT.get(key, [f'{row["muscle"]}_{row["segment"].lower()}'])
            names = [f'{n}_l' for n in names]
            if not all(n in segment_index for n in names) or not row['sd_mm']:
                continue  # a segment this model lacks, or a row without SD
            indices = [segment_index[n] for n in names]
            axis = 'ry' if row['plane'] == 'flexion_extension' else 'rx'
            arms = arm(indices, row['joint'], axis)
            if arms is None:
                continue  # a joint this model lacks
            if not np.any(np.asarray(arms)):
                # None of the model's segments for this row spans the joint (trapezius
                # middle at C5-C4, inferior at C7-C6): not comparable, rather than a miss.
                continue
            model_mm = 1e3 * np.asarray(arms) @ pcsa[indices] / pcsa[indices].sum()
            mean, sd = float(row['mean_mm']), float(row['sd_mm'])
            rows.append({'muscle': row['muscle'], 'segment': row['segment'],
                         'plane': row['plane'], 'joint': row['joint'], 'model_mm': model_mm,
                         'ackland_mm': mean, 'sd_mm': sd,
                         'within_1sd': abs(model_mm - mean) <= sd,
                         'within_2sd': abs(model_mm - mean) <= 2 * sd})
    return rows


def moment_arm_summary(rows):
    """
    Return per-muscle statistics of Ackland comparison rows (as ackland_comparison gives).

    A list of dicts, in the order muscles first appear: muscle, values, within_1sd,
    within_2sd, median_abs_error_mm (|model - Ackland|), and fe_residual_mm, the median
    signed Ackland - model of the muscle's flexion-extension rows (None without any). A
    path error is one muscle's own; the same residual in muscles in front of the joint axes
    and behind them points at the axes' antero-posterior position relative to the muscles.
    """
    groups = {}
    for row in rows:
        groups.setdefault(row['muscle'], []).append(row)
    summary = []
    for muscle, members in groups.items():
        errors = [row['model_mm'] - row['ackland_mm'] for row in members]
        sagittal = [row['ackland_mm'] - row['model_mm'] for row in members
                    if row['plane'] == 'flexion_extension']
        summary.append({
            'muscle': muscle, 'values': len(members),
            'within_1sd': sum(bool(row['within_1sd']) for row in members),
            'within_2sd': sum(bool(row['within_2sd']) for row in members),
            'median_abs_error_mm': float(np.median(np.abs(errors))),
            'fe_residual_mm': float(np.median(sagittal)) if sagittal else None})
    return summary


def moment_arm_rows(validation_dir):
    """Return Ackland 2011 rows with the dynamic model's moment arm (hinge, neutral) [mm]."""
    import mujoco
    from neck_sim.simulation import NeckModel
    neck = NeckModel()
    data = mujoco.MjData(neck.model)
    mujoco.mj_forward(neck.model, data)
    jacobian = neck.tendon_jacobian(data.ten_J)
    index = {n: i for i, n in enumerate(neck.muscle_names)}

    def hinge_arm(indices, joint, axis):
        if joint not in JOINT_OF:
            return None
        return -jacobian[indices, neck.dof_names.index(f'{JOINT_OF[joint]}_{axis}')]
    return ackland_comparison(validation_dir, index, neck.muscles.pcsa, hinge_arm)


def main(argv=None):
    """Compute everything, print the tables and write the report."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--out', default='docs/static_model')
    parser.add_argument('--envelope', type=int, default=72, help='horizontal directions')
    args = parser.parse_args(argv)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from neck_sim.model_builder import DATA_DIR
    validation_dir = DATA_DIR / 'validation'
    model = StaticModel.load()
    variants = {'full': MuscleAllocator(model, 'full'), 't1c7': MuscleAllocator(model, 't1c7'),
                'full, scapular <= 30 %': MuscleAllocator(model, 'full',
                                                          caps={'scapular': 0.3}),
                'full, scapular off': MuscleAllocator(model, 'full', caps={'scapular': 0.0}),
                'full, atlas (24 DOF)': MuscleAllocator(
                    StaticModel.load(STATIC_MODEL_FILES['atlas']), 'full')}
    lines = ['# Static model: strength, activation patterns, moment arms', '',
             "de Bruijn et al. 2016 sections 5-6, on this project's model. MVC by the exact "
             'method (linear program); forces in N at the head COG, twists in N m; T1-C7 '
             'moment = force x 0.15 m.', '', '## MVC', '',
             '| direction | ' + ' | '.join(variants) + ' | T1-C7 moment full (N m) | '
             'reduction t1c7 -> full | experiments (mean, SD) |',
             '|---|' + '---|' * (len(variants) + 3)]
    data = experimental(validation_dir)
    mvc_rows = []
    patterns = {}
    for direction in MVC_DIRECTIONS:
        values = {}
        for name, solver in variants.items():
            limit, at = solver.mvc(direction)
            values[name] = limit
            if name == 'full':
                half = solver.unit_direction(direction) * 0.5 * limit
                patterns[direction] = (at.activation,
                                       solver.allocate(half[:3], half[3:]).activation)
        twist = direction.startswith('axial')
        moment = values['full'] if twist else values['full'] * T1C7_ARM
        reduction = 1.0 - values['full'] / values['t1c7']
        key = {'flexion': 'flexion', 'extension': 'extension', 'lateral_left': 'lateral',
               'lateral_right': 'lateral', 'axial_rotation_left': 'axial_rotation',
               'axial_rotation_right': 'axial_rotation'}.get(direction)
        experiments = data.get(key, []) + (data.get(direction, []) if direction != key else [])
        text = '; '.join(f'{s} {m:.0f} ({sd:.0f})' for s, m, sd in experiments)
        lines.append(f'| {direction} | ' + ' | '.join(f'{values[n]:.1f}' for n in variants)
                     + f' | {moment:.1f} | {reduction:.0%} | {text} |')
        mvc_rows.append({'direction': direction, **values, 't1c7_moment_full_Nm': moment,
                         'reduction': reduction})
    with open(out / 'mvc.csv', 'w', newline='') as handle:
        writer = csv.DictWriter(handle, fieldnames=list(mvc_rows[0]), lineterminator='\n')
        writer.writeheader()
        writer.writerows(mvc_rows)
    print('\n'.join(lines))
    # Envelope: `args.envelope` horizontal force directions, both variants.
    angles = np.linspace(0.0, 2 * np.pi, args.envelope, endpoint=False)
    envelope = {name: [] for name in ('full', 't1c7')}
    for angle in angles:
        load = np.array([np.cos(angle), np.sin(angle), 0.0, 0.0, 0.0, 0.0])
        for name in envelope:
            envelope[name].append(variants[name].max_scale(load))
    with open(out / 'envelope.csv', 'w') as handle:
        handle.write('angle_deg,full_N,t1c7_N\n')
        for angle, full, simple in zip(angles, envelope['full'], envelope['t1c7']):
            handle.write(f'{np.degrees(angle):.1f},{full:.2f},{simple:.2f}\n')
    arms = moment_arm_rows(validation_dir)
    with open(out / 'moment_arms.csv', 'w', newline='') as handle:
        writer = csv.DictWriter(handle, fieldnames=list(arms[0]), lineterminator='\n')
        writer.writeheader()
        writer.writerows(arms)
    one = sum(r['within_1sd'] for r in arms)
    two = sum(r['within_2sd'] for r in arms)
    lines += ['', '## Moment arms against Ackland et al. 2011 (Table 5 of de Bruijn 2016)', '',
              f"{len(arms)} values compared (left-side segments, about the dynamic model's "
              f'joint axes in neutral): {one} ({one / len(arms):.0%}) within one SD, {two} '
              f'({two / len(arms):.0%}) within two SD. Rows at a joint that none of the '
              "row's model segments spans (trapezius middle at C5-C4, inferior at C7-C6) are "
              'not compared. Per value: moment_arms.csv.', '',
              '| muscle | values | within 1 SD | within 2 SD | median abs error (mm) | '
              'flexion-extension residual, Ackland - model (mm) |', '|---|---|---|---|---|---|']
    for group in moment_arm_summary(arms):
        residual = group['fe_residual_mm']
        lines.append(f"| {group['muscle']} | {group['values']} | {group['within_1sd']} | "
                     f"{group['within_2sd']} | {group['median_abs_error_mm']:.1f} | "
                     + ('' if residual is None else f'{residual:+.1f}') + ' |')
    sagittal = [r['ackland_mm'] - r['model_mm'] for r in arms
                if r['plane'] == 'flexion_extension']
    flexors = [r['ackland_mm'] - r['model_mm'] for r in arms
               if r['plane'] == 'flexion_extension' and r['ackland_mm'] > 0]
    extensors = [r['ackland_mm'] - r['model_mm'] for r in arms
                 if r['plane'] == 'flexion_extension' and r['ackland_mm'] < 0]
    lines += ['', f'Flexion-extension residual (Ackland - model), median: '
              f'{np.median(sagittal):+.1f} mm over {len(sagittal)} values; '
              f'{np.median(flexors):+.1f} mm where Ackland has a flexor arm '
              f'({len(flexors)}), {np.median(extensors):+.1f} mm where an extensor arm '
              f"({len(extensors)}). A path error is one muscle's own; about the same offset "
              'in front of the axes and behind them, in muscles whose paths were placed '
              'independently, is what one antero-posterior shift between the joint axes and '
              "the muscles gives (axes that far posterior of the model's, or the muscles "
              'that far anterior).']
    _plots(out, angles, envelope, data, patterns, model)
    lines += ['', '## Plots', '', '![strength envelope](strength_polar.png)', '',
              '![activation patterns](activation_patterns.png)', '']
    (out / 'report.md').write_text('\n'.join(lines) + '\n')
    print(f'moment arms: {one}/{len(arms)} within 1 SD, {two}/{len(arms)} within 2 SD')
    print(f'report: {out}')
    return 0


def _plots(out, angles, envelope, data, patterns, model):
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot
    figure = pyplot.figure(figsize=(7, 7))
    axes = figure.add_subplot(projection='polar')
    closed = np.append(angles, angles[0])
    for name, style in (('full', '-'), ('t1c7', '--')):
        values = np.append(envelope[name], envelope[name][0])
        axes.plot(closed, values, style, label=f'model, {name} equilibrium')
    experiment_angles = {'flexion': [0.0], 'extension': [np.pi],
                         'lateral': [np.pi / 2, -np.pi / 2], 'lateral_left': [np.pi / 2],
                         'lateral_right': [-np.pi / 2]}
    for key, where in experiment_angles.items():
        for study, mean, sd in data.get(key, []):
            for angle in where:
                axes.errorbar([angle], [mean], yerr=[sd], fmt='o', color='k', alpha=0.5,
                              capsize=3)
    axes.set_theta_zero_location('N')
    axes.set_title('Horizontal head-force MVC (N); 0 deg = flexion (anterior), 90 deg = left\n'
                   'dots: experiments (Table 6 of de Bruijn 2016), mean +/- SD', fontsize=9)
    axes.legend(loc='lower left', fontsize=8)
    figure.tight_layout()
    figure.savefig(out / 'strength_polar.png', dpi=110)
    pyplot.close(figure)
    figure, grid = pyplot.subplots(2, 4, figsize=(14, 7), subplot_kw={'projection': 'polar'})
    horizontal_angles = np.array([np.arctan2(MVC_DIRECTIONS[d][1], MVC_DIRECTIONS[d][0])
                                  for d in HORIZONTAL])
    order = np.argsort(horizontal_angles)
    closed = np.append(horizontal_angles[order], horizontal_angles[order][0])
    for axes, group in zip(grid.flat, PATTERN_GROUPS):
        for index, (label, style) in enumerate((('MVC', '-'), ('50 % MVC', '--'))):
            values = [side_activation(model, patterns[d][index], group, '_l') for d in HORIZONTAL]
            values = np.array(values)[order]
            axes.plot(closed, np.append(values, values[0]), style, label=f'left, {label}')
        axes.set_theta_zero_location('N')
        axes.set_ylim(0, 1)
        axes.set_title(group.replace('_', ' '), fontsize=9)
    grid.flat[0].legend(fontsize=7, loc='lower left')
    figure.suptitle('Left-side group activation (PCSA-weighted) per head-force direction; '
                    '0 deg = flexion, 90 deg = left (compare Siegmund 2007, Fig. 6 of '
                    'de Bruijn 2016)', fontsize=10)
    figure.tight_layout()
    figure.savefig(out / 'activation_patterns.png', dpi=100)
    pyplot.close(figure)


if __name__ == '__main__':
    sys.exit(main())
