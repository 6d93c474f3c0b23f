"""
Reports of the sensitivity and population studies (config/sweeps/*.yaml) under docs/studies.

    python -m neck_bringup.sweep_studies [--results reports/sweeps] [--out docs/studies]

Reads the results files of the sweeps one_at_a_time, sigma_max, icr_shift, population and,
if present, dynamic_check (run them with `make sweep SWEEP=config/sweeps/<name>.yaml`) and
writes report.md with the numbers behind every plot: tornado.png (one-at-a-time change of
full-equilibrium MVC per direction), sigma_max.png (MVC against sigma_max), icr_shift.png
(MVC against the joint centres' antero-posterior shift), population.png (MVC distributions
against the experimental means and SDs of the validation data). Plain Python (numpy,
matplotlib), no Ray.
"""

import argparse
import csv
import pathlib
import sys

import numpy as np

DIRECTIONS = ('flexion', 'extension', 'lateral_left', 'axial_rotation_left')
LABEL = {'flexion': 'flexion (N)', 'extension': 'extension (N)',
         'lateral_left': 'lateral bending (N)', 'axial_rotation_left': 'axial rotation (N m)'}
EXPERIMENT_KEY = {'flexion': 'flexion', 'extension': 'extension', 'lateral_left': 'lateral',
                  'axial_rotation_left': 'axial_rotation'}


def read_results(path):
    """Return the ok rows of a results file as dicts (numbers as floats where they parse)."""
    rows = []
    with open(path, newline='') as handle:
        for row in csv.DictReader(handle):
            if row['status'] != 'ok':
                continue
            parsed = {}
            for key, value in row.items():
                try:
                    parsed[key] = float(value)
                except (TypeError, ValueError):
                    parsed[key] = value
            rows.append(parsed)
    return rows


def parameter_columns(path):
    """Return the parameter columns of a results file (neither bookkeeping nor outputs)."""
    from neck_bringup.sweep import BASE_COLUMNS
    from neck_bringup.sweep_spec import OUTPUTS
    from neck_bringup.sweep_variant import output_columns
    skip = set(output_columns(OUTPUTS)) | set(BASE_COLUMNS)
    with open(path, newline='') as handle:
        header = next(csv.reader(handle))
    return [c for c in header if c not in skip]


def one_at_a_time(rows, parameters):
    """
    Return (nominal row, [(parameter, value, row)]) of a one-at-a-time sweep.

    The nominal row is the one whose parameters all equal the model's own (the first row of
    the description's order is not guaranteed in the file: tasks finish in any order).
    """
    from neck_bringup.sweep_spec import nominal_value
    nominal = {p: nominal_value(p) for p in parameters}

    def is_nominal(row, skip=None):
        return all(row[p] == nominal[p] or (isinstance(row[p], float)
                                            and np.isclose(row[p], float(nominal[p])))
                   for p in parameters if p != skip)
    base = next(r for r in rows if is_nominal(r))
    changes = []
    for parameter in parameters:
        varied = [row for row in rows if row is not base and is_nominal(row, skip=parameter)]
        # In the order of the value (the file's order is the order the tasks finished in).
        varied.sort(key=lambda row: (not isinstance(row[parameter], float), row[parameter]
                                     if isinstance(row[parameter], float)
                                     else str(row[parameter])))
        changes += [(parameter, row[parameter], row) for row in varied]
    return base, changes


def sensitivities(base, changes, directions=DIRECTIONS):
    """Return rows: parameter, value, relative MVC change per direction, d(MVC)/d(p)."""
    table = []
    for parameter, value, row in changes:
        entry = {'parameter': parameter, 'value': value}
        for d in directions:
            entry[d] = row[f'mvc_full.{d}'] / base[f'mvc_full.{d}'] - 1.0
            entry[f'reduction.{d}'] = row[f'reduction.{d}']
            if isinstance(value, float):
                delta = value - float(base[parameter])
                entry[f'slope.{d}'] = (row[f'mvc_full.{d}'] - base[f'mvc_full.{d}']) / delta
        entry['ackland_within_1sd'] = row.get('ackland_within_1sd')
        table.append(entry)
    return table


def _experiments():
    from neck_muscle_allocator.report import experimental
    from neck_sim.model_builder import DATA_DIR
    return experimental(DATA_DIR / 'validation')


def _unit(parameter):
    if parameter.startswith('icr_shift_ap'):
        return 1e3, 'mm'
    if parameter == 'sigma_max':
        return 1e-4, 'N/cm^2'
    return 1.0, ''


def _fmt_value(parameter, value):
    if isinstance(value, str):
        return value
    scale, unit = _unit(parameter)
    return f'{value * scale:g}{" " + unit if unit else ""}'


def write(results_dir, out):
    """Write the studies' report and plots into `out`; return the report path."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    results_dir, out = pathlib.Path(results_dir), pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    lines = ['# Sensitivity and population studies', '',
             'Generated by `python -m neck_bringup.sweep_studies` from the sweeps in '
             '`config/sweeps/` (run with `make sweep SWEEP=config/sweeps/<name>.yaml`). MVC by '
             'the exact method, full spinal equilibrium unless said; forces in N at the head '
             'COG, axial rotation in N m. The model as it stands on this commit.', '']
    # One at a time: tornado
    path = results_dir / 'one_at_a_time.csv'
    if path.is_file():
        rows = read_results(path)
        parameters = parameter_columns(path)
        base, changes = one_at_a_time(rows, parameters)
        table = sensitivities(base, changes)
        lines += ['## One at a time', '',
                  'Nominal MVC: ' + ', '.join(f'{d} {base[f"mvc_full.{d}"]:.1f}'
                                              for d in DIRECTIONS)
                  + f'; moment arms within 1 SD of Ackland 2011: '
                  f'{base["ackland_within_1sd"]:.0f} of {base["ackland_rows"]:.0f} rows.', '',
                  '| parameter | value | ' + ' | '.join(f'{d} change' for d in DIRECTIONS)
                  + ' | ' + ' | '.join(f'd{d}/dp' for d in DIRECTIONS)
                  + ' | flexion reduction | Ackland within 1 SD |',
                  '|' + '---|' * (4 + 2 * len(DIRECTIONS))]
        for entry in table:
            scale = _unit(entry['parameter'])[0]
            slopes = ['' if entry.get(f'slope.{d}') is None
                      else f'{entry[f"slope.{d}"] / scale:.3g}' for d in DIRECTIONS]
            value = _fmt_value(entry['parameter'], entry['value'])
            lines.append(f'| {entry["parameter"]} | {value}'
                         ' | ' + ' | '.join(f'{100 * entry[d]:+.1f} %' for d in DIRECTIONS)
                         + ' | ' + ' | '.join(slopes)
                         + f' | {100 * entry["reduction.flexion"]:.0f} % | '
                         f'{entry["ackland_within_1sd"]:.0f} |')
        lines += ['', 'Slopes per unit of the value column (N or N m per N/cm^2, per mm, per '
                  'unit scale). Tornado: ![tornado](tornado.png)', '']
        _tornado(plt, table, out / 'tornado.png')
    path = results_dir / 'sigma_max.csv'
    if path.is_file():
        rows = sorted(read_results(path), key=lambda r: r['sigma_max'])
        sigma = np.array([r['sigma_max'] for r in rows])
        lines += ['## MVC against sigma_max', '',
                  '| sigma_max (N/cm^2) | ' + ' | '.join(DIRECTIONS) + ' |',
                  '|' + '---|' * (1 + len(DIRECTIONS))]
        for r in rows:
            lines.append(f'| {r["sigma_max"] * 1e-4:g} | '
                         + ' | '.join(f'{r[f"mvc_full.{d}"]:.1f}' for d in DIRECTIONS) + ' |')
        lines += ['', 'Straight-line fit MVC = a sigma_max + b: a proportional law has b = 0.',
                  '', '| direction | a (per N/cm^2) | b | b / MVC at 70 N/cm^2 | max |fit '
                  'error| |', '|---|---|---|---|---|']
        proportional = {}
        for d in DIRECTIONS:
            mvc = np.array([r[f'mvc_full.{d}'] for r in rows])
            slope, intercept = np.polyfit(sigma * 1e-4, mvc, 1)
            nominal = np.interp(70.0, sigma * 1e-4, mvc)
            error = np.abs(slope * sigma * 1e-4 + intercept - mvc).max()
            lines.append(f'| {d} | {slope:.3f} | {intercept:+.2f} | '
                         f'{100 * intercept / nominal:+.1f} % | {error:.2g} |')
            proportional[d] = nominal * sigma * 1e-4 / 70.0
        _curves(plt, sigma * 1e-4, {'model': ('o-', lambda d: [r[f'mvc_full.{d}'] for r in rows]),
                                    'proportional through 70': ('k--', proportional.get)},
                'sigma_max (N/cm^2)', out / 'sigma_max.png')
        lines += ['', '![MVC against sigma_max](sigma_max.png)', '']
    path = results_dir / 'icr_shift.csv'
    if path.is_file():
        rows = sorted(read_results(path), key=lambda r: r['icr_shift_ap.all'])
        shift = np.array([r['icr_shift_ap.all'] for r in rows]) * 1e3
        lines += ["## MVC against the joint centres' antero-posterior position", '',
                  "All seven joint centres of the paper's static model moved together "
                  '(+ anterior).', '',
                  '| shift (mm) | ' + ' | '.join(DIRECTIONS) + ' | flexion reduction | '
                  'Ackland within 1 SD |', '|' + '---|' * (3 + len(DIRECTIONS))]
        for s, r in zip(shift, rows):
            lines.append(f'| {s:+.0f} | ' + ' | '.join(f'{r[f"mvc_full.{d}"]:.1f}'
                                                       for d in DIRECTIONS)
                         + f' | {100 * r["reduction.flexion"]:.0f} % | '
                         f'{r["ackland_within_1sd"]:.0f} |')
        _curves(plt, shift, {'full': ('o-', lambda d: [r[f'mvc_full.{d}'] for r in rows]),
                             'T1-C7 only': ('s--', lambda d: [r[f'mvc_t1c7.{d}'] for r in rows])},
                'joint centre shift, + anterior (mm)', out / 'icr_shift.png')
        lines += ['', '![MVC against joint centre shift](icr_shift.png)', '']
    path = results_dir / 'population.csv'
    if path.is_file():
        rows = read_results(path)
        experiments = _experiments()
        lines += ['## Population', '',
                  f'{len(rows)} variants (spreads stated in config/sweeps/population.yaml). '
                  'Model percentiles against the experimental means (SD):', '',
                  '| direction | model mean | model SD | 5 % | 50 % | 95 % | experiments |',
                  '|---|---|---|---|---|---|---|']
        fig, axes = plt.subplots(1, len(DIRECTIONS), figsize=(4 * len(DIRECTIONS), 3.4))
        for ax, d in zip(axes, DIRECTIONS):
            mvc = np.array([r[f'mvc_full.{d}'] for r in rows])
            data = experiments.get(EXPERIMENT_KEY[d], [])
            p5, p50, p95 = np.percentile(mvc, [5, 50, 95])
            lines.append(f'| {d} | {mvc.mean():.1f} | {mvc.std(ddof=1):.1f} | {p5:.1f} | '
                         f'{p50:.1f} | {p95:.1f} | '
                         + '; '.join(f'{s} {m:.0f} ({sd:.0f})' for s, m, sd in data) + ' |')
            ax.hist(mvc, bins=20, color='tab:blue', alpha=0.7, density=True, label='model')
            for k, (study, mean, sd) in enumerate(data):
                y = (k + 1) / (len(data) + 1) * ax.get_ylim()[1]
                ax.errorbar(mean, y, xerr=sd, fmt='o', color='k', ms=3, capsize=2)
                ax.annotate(study, (mean, y), fontsize=6, xytext=(3, 3),
                            textcoords='offset points')
            ax.set_xlabel(LABEL[d])
            ax.set_yticks([])
        axes[0].legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / 'population.png', dpi=90)
        plt.close(fig)
        lines += ['', 'Experiments: mean and SD as points with bars (moments / 0.15 m for the '
                  'force directions). ![population](population.png)', '']
    path = results_dir / 'dynamic_check.csv'
    if path.is_file():
        parameters = parameter_columns(path)
        # Tasks finish in any order: sort the rows so that the report does not depend on it.
        rows = sorted(read_results(path), key=lambda r: [str(r[p]) for p in parameters])
        lines += ['## Static-vs-dynamic agreement per variant', '',
                  '50 % MVC steps of config/sweeps/dynamic_check.yaml, in-process '
                  '(neck_bringup.static_dynamic).', '',
                  '| ' + ' | '.join(parameters) + ' | max deviation | mean deviation | max '
                  'joint-moment deviation | steps with buckling modes |',
                  '|' + '---|' * (len(parameters) + 4)]
        for r in rows:
            lines.append('| ' + ' | '.join(_fmt_value(p, r[p]) for p in parameters)
                         + f' | {100 * r["dyn_max_deviation"]:.1f} % | '
                         f'{100 * r["dyn_mean_deviation"]:.1f} % | '
                         f'{100 * r["dyn_max_joint_moment_deviation"]:.1f} % | '
                         f'{r["dyn_unstable_steps"]:.0f} |')
        lines.append('')
    report = out / 'report.md'
    report.write_text('\n'.join(lines) + '\n')
    return report


def _curves(plt, x, curves, xlabel, path):
    """
    Plot one panel per direction of MVC against `x` and save it to `path`.

    curves: {label: (matplotlib style, function direction -> values at x)}.
    """
    fig, axes = plt.subplots(1, len(DIRECTIONS), figsize=(4 * len(DIRECTIONS), 3.4))
    for ax, d in zip(axes, DIRECTIONS):
        for label, (style, values) in curves.items():
            ax.plot(x, values(d), style, label=label, lw=1 if style.startswith('k') else 1.5)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(LABEL[d])
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _tornado(plt, table, path):
    fig, axes = plt.subplots(1, len(DIRECTIONS), figsize=(4.2 * len(DIRECTIONS), 7),
                             sharey=True)
    labels = []
    for entry in table:
        labels.append(f'{entry["parameter"]} = {_fmt_value(entry["parameter"], entry["value"])}')
    order = np.argsort([-max(abs(e[d]) for d in DIRECTIONS) for e in table])[::-1]
    for ax, d in zip(axes, DIRECTIONS):
        values = [100 * table[i][d] for i in order]
        ax.barh(range(len(order)), values,
                color=['tab:red' if v < 0 else 'tab:blue' for v in values])
        ax.axvline(0.0, color='k', lw=0.8)
        ax.set_title(LABEL[d].split(' (')[0], fontsize=10)
        ax.set_xlabel('MVC change (%)')
        ax.grid(axis='x', alpha=0.3)
    axes[0].set_yticks(range(len(order)), [labels[i] for i in order], fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None):
    """Write the studies' report from the sweeps' results files."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--results', default='reports/sweeps',
                        help="directory of the sweeps' results files (relative to here)")
    parser.add_argument('--out', default='docs/studies')
    args = parser.parse_args(argv)
    if not pathlib.Path(args.results).is_dir():
        print(f'sweep_studies: no results directory {args.results}; run the sweeps first',
              file=sys.stderr)
        return 2
    print(f'report: {write(args.results, args.out)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
