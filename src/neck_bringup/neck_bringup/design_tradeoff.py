"""
Agreement against strength: one row per design of the static-vs-dynamic verification.

A design is a static model (the paper's 21 DOF or the 24-DOF atlas model), a head fixture of
the dynamic model ('rigid', the paper's weld, or 'vertical_free', free in vertical
translation as a subject's head is), the allocator's band (each equilibrium row within
a fraction of |M_des|: the paper's 1 %, or tighter) and the disc laws: de Bruijn 2016
Table 1 (the model), or, as sensitivity studies, Table 1's shear stiffness times 3 or 10
(the static model assumes rigid translations, so this measures how much of the deviation
the joints' shear compliance causes) or stiffened with the disc's own compressive force as
Gardner-Morse and Stokes 2003 measured (shear only, or shear and rotations; neck_sim.passive
PRELOAD_FACTORS). With other disc laws the static model is rebuilt from that dynamic model.
For each design the paper's protocol is played in one process
(neck_bringup.static_dynamic.run_protocol, the validator's own steady-state and deviation
code) and the exact MVC of the same static model and band is
computed per direction, with the T1-C7-only to full reduction. Nothing is tuned here: the
table shows what each choice costs.

Writes --out (default docs/verification/tradeoff): tradeoff.md and tradeoff.csv.

Usage: python -m neck_bringup.design_tradeoff [--protocol FILE] [--out DIR]
"""

import argparse
import csv
import pathlib
import sys
import time

from neck_bringup.experiment import load_protocol
from neck_bringup.static_dynamic import REPO, run_protocol
import numpy as np

# Disc laws: name -> IntervertebralLaws arguments ('Table 1' is the model).
DISC_LAWS = {'Table 1': {}, 'shear x3': {'shear_scale': 3.0},
             'shear x10': {'shear_scale': 10.0},
             'preload-stiffened shear': {'preload': 'shear'},
             'preload-stiffened shear and rotation': {'preload': 'all'},
             'upper joints in contact shear': {'upper_shear': 'contact'},
             'shear x10, upper joints in contact shear': {'shear_scale': 10.0,
                                                          'upper_shear': 'contact'},
             'muscle short-range stiffness q=10': {'short_range_stiffness': 10.0},
             'muscle short-range stiffness q=40': {'short_range_stiffness': 40.0},
             'scapular muscles off': {'caps': {'scapular': 0.0}},
             'lower facets open 3 mm': {'lower_facet_gap': 0.003},
             'compression x10': {'compression_scale': 10.0},
             'shear x10, compression x10': {'shear_scale': 10.0, 'compression_scale': 10.0}}
# Study laws that are model options rather than disc-law arguments.
MODEL_OPTION_LAWS = ('short_range_stiffness',)
# Study laws set on the built dynamic model: the clearance [m] of the C2-T1 facets (the
# model's 0.5 mm lets them close at extension MVC; at 3 mm they never engage).
MODEL_ATTRIBUTE_LAWS = ('lower_facet_gap',)
# Study laws that are the allocator's (activation caps): the dynamic model keeps Table 1.
ALLOCATOR_LAWS = ('caps',)
# (static model, fixture, band, disc laws): the paper's reproduction first, then the
# alternatives, then the disc-law studies (not the model: Table 1 fixes the disc laws).
DESIGNS = (
    ('paper', 'rigid', 0.01, 'Table 1'),
    ('paper', 'vertical_free', 0.01, 'Table 1'),
    ('atlas', 'rigid', 0.01, 'Table 1'),
    ('atlas', 'vertical_free', 0.01, 'Table 1'),
    ('atlas', 'vertical_free', 0.005, 'Table 1'),
    ('atlas', 'vertical_free', 0.001, 'Table 1'),
    ('paper', 'vertical_free', 0.001, 'Table 1'),
    ('atlas', 'vertical_free', 0.01, 'shear x3'),
    ('atlas', 'vertical_free', 0.01, 'shear x10'),
    ('paper', 'vertical_free', 0.01, 'shear x10'),
    ('atlas', 'vertical_free', 0.01, 'preload-stiffened shear'),
    ('paper', 'vertical_free', 0.01, 'preload-stiffened shear'),
    ('atlas', 'vertical_free', 0.01, 'preload-stiffened shear and rotation'),
    ('atlas', 'vertical_free', 0.01, 'upper joints in contact shear'),
    ('paper', 'vertical_free', 0.01, 'upper joints in contact shear'),
    ('atlas', 'vertical_free', 0.01, 'shear x10, upper joints in contact shear'),
    ('atlas', 'vertical_free', 0.01, 'muscle short-range stiffness q=10'),
    ('atlas', 'vertical_free', 0.01, 'muscle short-range stiffness q=40'),
    ('atlas', 'vertical_free', 0.01, 'scapular muscles off'),
    ('paper', 'vertical_free', 0.01, 'scapular muscles off'),
    ('atlas', 'vertical_free', 0.01, 'lower facets open 3 mm'),
    ('paper', 'vertical_free', 0.01, 'lower facets open 3 mm'),
    ('atlas', 'vertical_free', 0.01, 'compression x10'),
    ('atlas', 'vertical_free', 0.01, 'shear x10, compression x10'),
    ('atlas', 'vertical_free', 0.001, 'shear x10'),
    ('atlas', 'vertical_free', 0.001, 'shear x10, compression x10'),
    ('paper', 'vertical_free', 0.01, 'shear x10, compression x10'),
    ('paper', 'vertical_free', 0.001, 'shear x10, compression x10'),
)
MVC_DIRECTIONS = ('flexion', 'extension', 'lateral_left', 'axial_rotation_left')
# Ranges of the experimental study means (validation/mvc_head_force.csv, mvc_moment_t1c7.csv
# divided by the 0.15 m T1-C7 lever): N, N m for axial rotation.
EXPERIMENTS = {'flexion': (130.0, 211.0), 'extension': (219.0, 347.0),
               'lateral_left': (150.0, 307.0), 'axial_rotation_left': (11.0, 19.0)}


def strength(static_model, tolerance, caps=None):
    """Return {direction: (full MVC, T1-C7-only MVC)} [N or N m] at `tolerance` (and caps)."""
    from neck_muscle_allocator.allocator import MuscleAllocator
    full = MuscleAllocator(static_model, 'full', tolerance=tolerance, caps=caps)
    t1c7 = MuscleAllocator(static_model, 't1c7', tolerance=tolerance, caps=caps)
    return {d: (full.max_scale(full.unit_direction(d)), t1c7.max_scale(t1c7.unit_direction(d)))
            for d in MVC_DIRECTIONS}


def disc_variant(name, fixture, laws):
    """Return (dynamic model, static model `name`) with the study laws DISC_LAWS[laws]."""
    from neck_muscle_allocator.static_model import build_static_model
    from neck_sim.passive import IntervertebralLaws
    from neck_sim.simulation import ModelOptions, NeckModel
    arguments = DISC_LAWS[laws]
    options = {k: v for k, v in arguments.items() if k in MODEL_OPTION_LAWS}
    neck = NeckModel(ModelOptions(fixture=fixture, **options))
    neck.intervertebral = IntervertebralLaws(
        **{k: v for k, v in arguments.items()
           if k not in MODEL_OPTION_LAWS + ALLOCATOR_LAWS + MODEL_ATTRIBUTE_LAWS})
    if 'lower_facet_gap' in arguments:
        lower = np.array(['_facet_' in facet.name for facet in neck.tables.facets])
        neck.facet_gap = np.where(lower, arguments['lower_facet_gap'], neck.facet_gap)
    return neck, build_static_model(neck, joint_set=name)


def evaluate(design, protocol, static_models, models, progress=print):
    """Return the figures of one design (dict) from its protocol run and its MVC."""
    name, fixture, tolerance, laws = design
    started = time.monotonic()
    caps = DISC_LAWS[laws].get('caps')
    if all(key in ALLOCATOR_LAWS for key in DISC_LAWS[laws]):  # Table 1's dynamic model
        neck, static = models[fixture], static_models[name]
    else:
        neck, static = disc_variant(name, fixture, laws)
    results, _ = run_protocol(protocol, static, fixture=fixture, neck_model=neck,
                              tolerance=tolerance, progress=None, caps=caps)
    deviation = np.array([r['figures']['relative_deviation'] for r in results])
    neutral = np.array([r['neutral_deviation'] for r in results])
    mvc = strength(static, tolerance, caps)
    row = {'static_model': name, 'fixture': fixture, 'band_percent': 100 * tolerance,
           'disc_laws': laws,
           'max_deviation_percent': 100 * float(deviation.max()),
           'mean_deviation_percent': 100 * float(deviation.mean()),
           'max_neutral_deviation_percent': 100 * float(neutral.max()),
           'mean_neutral_deviation_percent': 100 * float(neutral.mean()),
           'max_skull_mm': max(r['skull_mm'] for r in results),
           'steps_unstable': sum(r['unstable_modes'] > 0 for r in results),
           'steps_unsettled': sum(not r['settled'] for r in results)}
    for direction, (full, t1c7) in mvc.items():
        row[f'mvc_{direction}'] = full
        row[f'reduction_{direction}_percent'] = 100 * (1 - full / t1c7)
    row['mvc_in_range'] = all(EXPERIMENTS[d][0] <= mvc[d][0] <= EXPERIMENTS[d][1]
                              for d in MVC_DIRECTIONS)
    if progress:
        progress(f'{name}, {fixture}, band {100 * tolerance:g} %, {laws}: deviation '
                 f'{row["max_deviation_percent"]:.1f} % max, {row["mean_deviation_percent"]:.1f}'
                 f' % mean; flexion MVC {mvc["flexion"][0]:.0f} N '
                 f'({time.monotonic() - started:.0f} s)')
    return row


def write(rows, out):
    """Write tradeoff.csv and tradeoff.md into `out`; return the markdown path."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / 'tradeoff.csv', 'w', newline='') as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]), lineterminator='\n')
        writer.writeheader()
        writer.writerows({k: (f'{v:.4g}' if isinstance(v, float) else v) for k, v in r.items()}
                         for r in rows)
    ranges = ' / '.join(f'{lo:g}-{hi:g}' for lo, hi in EXPERIMENTS.values())
    lines = ['# Agreement against strength, one row per design', '',
             "Generated by `python -m neck_bringup.design_tradeoff`: the paper's protocol "
             '(MVC and 50 % MVC, eight directions, twist both ways) in one process per design; '
             'deviation along the request as the validator computes it; exact MVC of the same '
             'static model and band, full spinal equilibrium, and in brackets the reduction '
             'from T1-C7-only to full equilibrium (the paper: flexion 46 %, axial rotation '
             f'81 %, extension 3 %). Experiments (range of study means): {ranges} '
             '(flexion, extension, lateral bending in N; axial rotation in N m).', '',
             '| static model | fixture | band | laws | deviation max / mean | '
             'at neutral max / mean | '
             'skull motion max | steps with buckling modes | steps not settled in 1 s | '
             'MVC flexion | extension | lateral | axial rotation | MVC in the experimental '
             'ranges |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        cells = [f'{r[f"mvc_{d}"]:.{1 if d.startswith("axial") else 0}f} '
                 f'({r[f"reduction_{d}_percent"]:.0f} %)' for d in MVC_DIRECTIONS]
        shear = r['disc_laws'] + ('' if r['disc_laws'] == 'Table 1' else ' (study)')
        lines.append(f'| {r["static_model"]} | {r["fixture"]} | {r["band_percent"]:g} % | '
                     f'{shear} | {r["max_deviation_percent"]:.1f} / '
                     f'{r["mean_deviation_percent"]:.1f} % | '
                     f'{r["max_neutral_deviation_percent"]:.1f} / '
                     f'{r["mean_neutral_deviation_percent"]:.1f} % | '
                     f'{r["max_skull_mm"]:.1f} mm | {r["steps_unstable"]} of 20 | '
                     f'{r["steps_unsettled"]} | '
                     + ' | '.join(cells) + f' | {"yes" if r["mvc_in_range"] else "no"} |')
    lines += ['', "At neutral: the deviation of the fixture load the dynamic model's rotational "
              "equations imply at the neutral posture under each step's activations (no "
              'deformation; the column of that name in the static-vs-dynamic reports): what '
              "the design's static and dynamic equations disagree on before the spine "
              'deforms.',
              '', 'Band: each equilibrium row of the static model within that fraction of '
              '|M_des| (the paper: 1 %, "insensitive between 0.5 and 2 %"). The residual it '
              'allows (about 1 N m per row at MVC) rotates the soft upper joints (at 1 N m '
              'C0-C1 rotates 7.2 deg in flexion and 20.2 in extension, Panjabi 2001) several '
              'degrees in the dynamic model; a '
              'tighter band lowers the largest deviation, not the mean, and takes away the '
              'strength the band lends, so MVC leaves the experimental ranges. Disc laws '
              '(study rows, not the '
              "model): the static model treats the joints' translations as rigid (de Bruijn "
              "2016 section 5); the dynamic model's discs follow Table 1 (62, 50, 73 N/mm, "
              'Moroney et al. 1988, tested with at most 73.6 N of compression), so the '
              "muscles' shear translates the vertebrae and the held neck buckles in shear. "
              "Shear x3 and x10 (the discs' shear) show how much of the deviation that causes "
              '(the factors are '
              'not measured); the preload-stiffened rows multiply the disc laws by the '
              'stiffening that Gardner-Morse and Stokes 2003 (J Orthop Res 21:547) measured '
              'under 200 and 400 N of compression (2.2 and 2.9 times; porcine lumbar '
              "segments), at each disc's own compressive force. Upper joints in contact "
              "shear: C2-C1 and C1-C0, which have no disc, resist shear with the facets' "
              "contact stiffness (1644 N/mm) instead of Table 1's. Muscle short-range "
              'stiffness: each active segment also a spring of q F_0 / l_0 about its neutral '
              'length within 2 % of l_opt (hill.MuscleSet; the form and the q of 10-40 of '
              'the spinal-stability literature), set when the activation is: the spine '
              "compresses and deforms under the muscles' pull, so the springs shorten and "
              "take force off the muscles, and the deviation grows with q. A real muscle's "
              'short-range stiffness acts about the length at which its force developed, '
              'so it cannot hold the neck nearer the static model in steady state. Scapular '
              'muscles off: the allocator (MVC and every step) without the muscles that run '
              'to the scapula and clavicle (trapezius, levator scapulae, rhomboid minor: caps '
              'scapular = 0), whose shoulder girdle is fixed to T1 in both models; the dynamic '
              'model is Table 1. Lower facets open 3 mm: the C2-T1 facets, which close at '
              'extension MVC (the model has 0.5 mm of clearance) and then carry about 150 N '
              'each and some N m of the joint moments, never engage: the static model has no '
              'facets, so this row shows how much of the deviation their load is. '
              "Compression x10: every joint's compression law ten times stiffer (the spine "
              "shortens less under the muscles' pull; not measured). Alone it changes "
              "little, nor does the band or the discs' shear alone; together (band 0.1 %, "
              'shear and compression x10) the atlas model comes near the 5 % target: the '
              "deformation that remains comes from the joints' translations, which the "
              'static model holds rigid, and from the residual the band allows, both at once '
              '(and the strength then leaves the experimental ranges).', '']
    (out / 'tradeoff.md').write_text('\n'.join(lines))
    return out / 'tradeoff.md'


def main(argv=None):
    """Evaluate every design of DESIGNS and write the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--protocol', default=str(REPO / 'config/protocols/paper.yaml'))
    parser.add_argument('--out', default=str(REPO / 'docs/verification/tradeoff'))
    args = parser.parse_args(argv)
    from neck_muscle_allocator.static_model import STATIC_MODEL_FILES, StaticModel
    from neck_sim.simulation import ModelOptions, NeckModel
    protocol = load_protocol(args.protocol)
    static_models = {name: StaticModel.load(path) for name, path in STATIC_MODEL_FILES.items()}
    models = {fixture: NeckModel(ModelOptions(fixture=fixture))
              for fixture in ('rigid', 'vertical_free')}
    rows = []
    for number, design in enumerate(DESIGNS, start=1):
        print(f'[{number}/{len(DESIGNS)}] ', end='', flush=True)
        rows.append(evaluate(design, protocol, static_models, models))
    print(f'table: {write(rows, args.out)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
