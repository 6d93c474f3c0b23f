"""Sweep descriptions, sampling and one variant's evaluation, without Ray."""

import dataclasses
import pathlib

from neck_bringup import sweep, sweep_spec, sweep_variant
from neck_muscle_allocator.static_model import StaticModel
import numpy as np
import pytest

GROUPS = set(StaticModel.load().muscle_groups)
REPO = pathlib.Path(__file__).resolve().parents[3]


def report_flexion_mvc():
    """Return the full-equilibrium flexion MVC [N] of docs/static_model/mvc.csv."""
    import csv
    with open(REPO / 'docs' / 'static_model' / 'mvc.csv', newline='') as handle:
        return next(float(row['full']) for row in csv.DictReader(handle)
                    if row['direction'] == 'flexion')


def write(tmp_path, text, name='s.yaml'):
    """Write a sweep description into tmp_path; return its path."""
    path = tmp_path / name
    path.write_text(text)
    return path


BASE = 'name: t\nsampling: {method: one_at_a_time}\noutputs: [mvc]\nparameters:\n'


@pytest.mark.parametrize('body, field', [
    ('  sigma: {low: 1, high: 2}\n', 'parameters.sigma: unknown parameter'),
    ('  pcsa_scale.nosuch: {low: 0.8, high: 1.2}\n', "unknown muscle group 'nosuch'"),
    ('  icr_shift_ap.C9_C8: {low: -0.001, high: 0.001}\n', "unknown joint 'C9_C8'"),
    ('  sigma_max: {low: 8.0e+5, high: 6.0e+5}\n', 'must be below high'),
    ('  sigma_max: {low: -1, high: 6.0e+5}\n', 'parameters.sigma_max.low: -1 is outside'),
    ('  sigma_max: {low: .nan, high: 6.0e+5}\n', 'expected a finite number'),
    ('  icr_shift_ap.all: {low: -0.1, high: 0.001}\n', 'icr_shift_ap.all.low: -0.1 is outside'),
    ('  strength_rule: {values: [borst]}\n', "'borst' is not one of"),
    ('  static_model: {values: [/no/such/file.npz]}\n', 'does not exist'),
    ('  sigma_max: {nominal: 7.0e+5}\n', 'one_at_a_time needs low and high'),
    ('  sigma_max: {low: 1, high: 2, step: 3}\n', 'parameters.sigma_max.step: unknown key'),
])
def test_bad_parameters_are_refused_naming_the_field(tmp_path, body, field):
    """Every error names the file and the field."""
    path = write(tmp_path, BASE + body)
    with pytest.raises(sweep_spec.SweepError, match=field) as error:
        sweep_spec.load_sweep(path, GROUPS)
    assert str(path) in str(error.value)


@pytest.mark.parametrize('text, message', [
    ('name: t\nsampling: {method: sobol}\nparameters: {sigma_max: {values: [1]}}\n',
     'sampling.method'),
    ('name: t\nsampling: {method: latin_hypercube, seed: 1}\n'
     'parameters: {sigma_max: {low: 1, high: 2}}\n', 'sampling.count'),
    ('name: t\nsampling: {method: grid}\nparameters: {sigma_max: {low: 1, high: 2}}\n',
     'grid needs values'),
    ('name: t\nsampling: {method: grid}\nparameters: {sigma_max: {values: [1]}}\n'
     'outputs: [strength]\n', 'outputs[0]'),
    ('name: t\nsampling: {method: grid}\nparameters: {}\n', 'parameters: expected'),
    ('name: "a b"\nsampling: {method: grid}\nparameters: {sigma_max: {values: [1]}}\n',
     'name: expected'),
    ('name: t\nsampling: {method: grid}\nparameters: {sigma_max: {values: [1]}}\n'
     'static_dynamic: {steps: [sideways]}\n', 'static_dynamic.steps[0]'),
    ('name: t\nsampling: [grid\n', 'not valid YAML'),
])
def test_bad_files_are_refused(tmp_path, text, message):
    """Sampling, outputs, names and YAML errors are refused before anything runs."""
    with pytest.raises(sweep_spec.SweepError, match=message.replace('[', r'\[')):
        sweep_spec.load_sweep(write(tmp_path, text), GROUPS)


def test_shipped_descriptions_load():
    """Every description in config/sweeps is valid and has variants."""
    paths = sorted((REPO / 'config' / 'sweeps').glob('*.yaml'))
    assert {p.stem for p in paths} >= {'smoke', 'one_at_a_time', 'population'}
    for path in paths:
        assert sweep_spec.variants(sweep_spec.load_sweep(path, GROUPS))


def test_sampling_methods(tmp_path):
    """One at a time, grid, Monte Carlo and Latin hypercube give the variants they promise."""
    oat = sweep_spec.load_sweep(write(tmp_path, BASE + (
        '  sigma_max: {low: 6.0e+5, high: 8.0e+5}\n'
        '  strength_rule: {values: [hyoid, vivaplus]}\n')), GROUPS)
    variants = sweep_spec.variants(oat)
    assert variants[0] == {'sigma_max': 7.0e5, 'strength_rule': 'hyoid'}
    assert len(variants) == 4  # nominal, two sigma values, vivaplus (hyoid is nominal)
    grid = sweep_spec.load_sweep(write(tmp_path, 'name: g\nsampling: {method: grid}\n'
                                       'parameters:\n  sigma_max: {values: [6.0e+5, 7.0e+5]}\n'
                                       '  icr_shift_ap.all: {values: [-0.001, 0, 0.001]}\n'),
                                 GROUPS)
    assert len(sweep_spec.variants(grid)) == 6
    text = ('name: m\nsampling: {method: latin_hypercube, count: 50, seed: 3}\nparameters:\n'
            '  sigma_max: {low: 6.0e+5, high: 8.0e+5}\n'
            '  pcsa_scale.all: {distribution: normal, mean: 1, sd: 0.2, low: 0.5, high: 1.5}\n')
    lhs = sweep_spec.load_sweep(write(tmp_path, text), GROUPS)
    samples = sweep_spec.variants(lhs)
    sigma = np.array([v['sigma_max'] for v in samples])
    strata = np.floor((sigma - 6.0e5) / 2.0e5 * 50).astype(int)
    assert sorted(strata) == list(range(50))  # one sample per stratum
    assert samples == sweep_spec.variants(lhs)  # the seed fixes them
    scale = np.array([v['pcsa_scale.all'] for v in samples])
    assert abs(scale.mean() - 1.0) < 0.05 and 0.15 < scale.std() < 0.25
    mc = sweep_spec.load_sweep(write(tmp_path, text.replace('latin_hypercube',
                                                            'monte_carlo')), GROUPS)
    assert len(sweep_spec.variants(mc)) == 50


def test_variant_ids_are_stable():
    """The id depends on the values, not on the order of the parameters."""
    a = sweep_spec.variant_id({'sigma_max': 7e5, 'strength_rule': 'hyoid'})
    assert a == sweep_spec.variant_id({'strength_rule': 'hyoid', 'sigma_max': 7e5})
    assert a != sweep_spec.variant_id({'sigma_max': 7.1e5, 'strength_rule': 'hyoid'})


def test_static_model_variant():
    """sigma_max and PCSA scale F_max; a zero ICR shift rebuilds the shipped arrays."""
    shipped = StaticModel.load()
    double = sweep_variant.static_model_variant({'sigma_max': 2 * shipped.sigma_max})
    assert np.allclose(double.max_force, 2 * shipped.max_force)
    scm = np.array(shipped.muscle_groups) == 'sternocleidomastoid'
    scaled = sweep_variant.static_model_variant({'pcsa_scale.sternocleidomastoid': 1.5})
    assert np.allclose(scaled.pcsa[scm], 1.5 * shipped.pcsa[scm])
    assert np.allclose(scaled.pcsa[~scm], shipped.pcsa[~scm])
    rebuilt = sweep_variant.static_model_variant({'icr_shift_ap.all': 1e-12})
    assert np.allclose(rebuilt.moment_arms, shipped.moment_arms, atol=1e-9)
    assert np.allclose(rebuilt.passive_moment, shipped.passive_moment, atol=1e-9)
    moved = sweep_variant.static_model_variant({'icr_shift_ap.C4_C3': 0.002})
    assert moved.icr[4, 0] == pytest.approx(shipped.icr[4, 0] + 0.002)
    assert np.allclose(moved.moment_arms[:, :12], shipped.moment_arms[:, :12])
    assert not np.allclose(moved.moment_arms[:, 12:15], shipped.moment_arms[:, 12:15])
    assert shipped.max_force is not double.max_force  # the cached model is untouched
    assert np.allclose(StaticModel.load().max_force, shipped.max_force)
    with pytest.raises(ValueError, match='C1_C0'):
        sweep_variant.static_model_variant({'icr_shift_ap.C1_C0': 0.001})


def test_evaluate_mvc_and_moment_arms():
    """
    The nominal variant gives the report's MVC; sigma_max scales it nearly in proportion.

    Not exactly: the head's weight (M_pas) is a fixed flexion moment, so +20 % strength buys
    more than 20 % extension. Flexion gains a little more than 20 % too: its limit is the
    extension the suboccipital muscles can give at C1-C0 (against the excess flexion of the
    hyoid muscles there), and the head's weight works against that as well.
    """
    nominal = sweep_variant.evaluate({}, ['mvc', 'moment_arms'])
    assert set(sweep_variant.output_columns(['mvc', 'moment_arms'])) <= set(nominal)
    assert nominal['mvc_full.flexion'] == pytest.approx(report_flexion_mvc(), abs=0.05)
    assert 0 < nominal['ackland_within_1sd'] <= nominal['ackland_rows']
    stronger = sweep_variant.evaluate({'sigma_max': 8.4e5}, ['mvc'])
    for direction in ('flexion', 'extension', 'lateral_left', 'axial_rotation_left'):
        ratio = stronger[f'mvc_full.{direction}'] / nominal[f'mvc_full.{direction}']
        assert 1.19 < ratio < 1.21, direction
    assert stronger['mvc_full.extension'] / nominal['mvc_full.extension'] > 1.2


def test_run_one_records_a_failure(tmp_path):
    """A variant that cannot be built is returned as failed with its error."""
    broken = tmp_path / 'broken.npz'
    broken.write_bytes(b'not a zip file')
    status, error, figures = sweep.run_one({'static_model': str(broken)}, ['mvc'], {})
    assert status == 'failed' and 'broken.npz' in error and figures == {}


def test_results_file_of_another_sweep_is_refused(tmp_path):
    """Resuming into a file with other columns is refused, not mixed."""
    path = tmp_path / 'r.csv'
    path.write_text('variant_id,status,error,sigma_max\n')
    oat = sweep_spec.load_sweep(write(tmp_path, BASE + '  sigma_max: {low: 6.0e+5, '
                                                       'high: 8.0e+5}\n'), GROUPS)
    with pytest.raises(sweep.SweepRunError, match='another sweep'):
        sweep.read_done(path, sweep.result_columns(oat))
    empty = sweep.read_done(tmp_path / 'none.csv', sweep.result_columns(oat))
    assert empty == set()


def test_results_of_another_model_are_moved_aside(tmp_path):
    """A results file computed with another model is renamed and nothing counts as done."""
    oat = sweep_spec.load_sweep(write(tmp_path, BASE + '  sigma_max: {low: 6.0e+5, '
                                                       'high: 8.0e+5}\n'), GROUPS)
    columns = sweep.result_columns(oat)
    current = sweep.current_model_hash()
    path = tmp_path / 'r.csv'

    def results(model):
        values = {'variant_id': 'v1', 'status': 'ok', 'error': '', 'model_hash': model}
        row = ','.join(values.get(c, '1') for c in columns)
        path.write_text(','.join(columns) + '\n' + row + '\n')

    results(current)
    assert sweep.read_done(path, columns, model_hash=current) == {'v1'}
    results('0123456789abcdef')
    assert sweep.read_done(path, columns, model_hash=current) == set()
    assert not path.exists() and (tmp_path / 'r.stale-0123456789ab.csv').is_file()
    # An older file without the column (no model recorded) is stale too.
    path.write_text('variant_id,status,error,sigma_max\nv1,ok,,1\n')
    assert sweep.read_done(path, columns, model_hash=current) == set()
    assert (tmp_path / 'r.stale-none.csv').is_file()


def test_dataclass_copy_keeps_cache_clean():
    """static_model_variant never writes into the cached shipped model."""
    cached = sweep_variant._shipped_static_model('paper')
    before = cached.max_force.copy()
    sweep_variant.static_model_variant({'pcsa_scale.all': 3.0, 'sigma_max': 1e6})
    assert np.array_equal(cached.max_force, before)
    assert dataclasses.is_dataclass(cached)


def test_studies_report_from_results(tmp_path):
    """sweep_studies writes the report and plots from results files in the runner's format."""
    import csv

    from neck_bringup import sweep_studies
    results = tmp_path / 'results'
    results.mkdir()
    for name, parameter, values in (('sigma_max', 'sigma_max', [6.0e5, 7.0e5, 8.0e5]),
                                    ('icr_shift', 'icr_shift_ap.all', [-0.002, 0.0, 0.002])):
        text = (f'name: {name}\nsampling: {{method: grid}}\noutputs: [mvc, moment_arms]\n'
                f'parameters:\n  {parameter}: {{values: {values}}}\n')
        description = sweep_spec.load_sweep(write(tmp_path, text, f'{name}.yaml'), GROUPS)
        with open(results / f'{name}.csv', 'w', newline='') as handle:
            writer = csv.DictWriter(handle, sweep.result_columns(description))
            writer.writeheader()
            for variant in sweep_spec.variants(description):
                status, error, figures = sweep.run_one(variant, description.outputs, {})
                writer.writerow({'variant_id': sweep_spec.variant_id(variant),
                                 'status': status, 'error': error, **variant, **figures})
    report = sweep_studies.write(results, tmp_path / 'out')
    text = report.read_text()
    assert '## MVC against sigma_max' in text and 'antero-posterior' in text
    # The nominal row of the sigma_max table is the static model report's MVC.
    assert f'| 70 | {report_flexion_mvc():.1f} |' in text
    for plot in ('sigma_max.png', 'icr_shift.png'):
        assert (tmp_path / 'out' / plot).stat().st_size > 1000
