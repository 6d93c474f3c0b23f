"""The in-process static-vs-dynamic verification (neck_bringup.static_dynamic)."""

import csv
import re

from neck_bringup import static_dynamic, validation
from neck_bringup.experiment import Protocol, Step
from neck_muscle_allocator.static_model import StaticModel
import numpy as np


def test_one_step_run_and_report(tmp_path):
    """A 50 % extension step settles, the skull stays put, the files hold the 6-D wrenches."""
    protocol = Protocol('one_step', 'full', 0.2,
                        [Step('extension_50', 1.0, direction='extension', fraction=0.5)])
    results, traces = static_dynamic.run_protocol(protocol, StaticModel.load(), progress=None)
    (result,) = results
    assert result['settled']
    assert result['skull_mm'] < 0.1 and result['skull_deg'] < 0.05
    figures = validation.compare(result['requested'], result['static'], result['dynamic'])
    assert figures['relative_deviation'] == result['figures']['relative_deviation']
    times, loads = traces['extension_50']
    assert loads.shape == (len(times), 6) and len(times) == 100
    largest, mean = static_dynamic.write_report(results, traces, tmp_path, 'test', 'paper')
    assert largest == mean == result['figures']['relative_deviation']
    with open(tmp_path / 'deviation.csv', newline='') as handle:
        (row,) = list(csv.DictReader(handle))
    assert np.allclose([float(row[f'dynamic_{a}']) for a in static_dynamic.AXES],
                       result['dynamic'], atol=1e-3)
    text = (tmp_path / 'report.md').read_text()
    assert f'Largest deviation: {100 * largest:.1f} %' in text
    for name in ('wrench_over_time.png', 'joint_rotations.png'):
        assert (tmp_path / name).stat().st_size > 1000


def test_missing_protocol_is_a_clear_error(tmp_path, capsys):
    """A protocol file that does not exist: exit 2, the path named, nothing written."""
    out = tmp_path / 'report'
    assert static_dynamic.main(['--protocol', str(tmp_path / 'none.yaml'),
                                '--out', str(out)]) == 2
    assert 'none.yaml' in capsys.readouterr().err
    assert not out.exists()


def test_vertical_free_fixture_run_reports_it(tmp_path):
    """The carriage fixture: no vertical load, the fixture and joint moments in the report."""
    protocol = Protocol('one_step', 'full', 0.2,
                        [Step('extension_50', 1.0, direction='extension', fraction=0.5)])
    model = StaticModel.load()
    results, traces = static_dynamic.run_protocol(protocol, model, progress=None,
                                                  fixture='vertical_free')
    (result,) = results
    assert abs(result['dynamic'][2]) < 0.5
    assert result['unstable_modes'] == 0
    static_dynamic.write_report(results, traces, tmp_path, 'test', 'paper', 'vertical_free',
                                model.load_map)
    text = (tmp_path / 'report.md').read_text()
    assert 'Fixture: vertical_free' in text
    expected = static_dynamic.joint_moment_deviation(model.load_map, result['static'],
                                                     result['dynamic'])
    assert f'| {100 * expected:.1f} % |' in text


def test_design_tradeoff_row_and_table(tmp_path):
    """One design on a one-step protocol: figures from the run and the MVC; the table."""
    from neck_bringup import design_tradeoff
    from neck_muscle_allocator.static_model import STATIC_MODEL_FILES
    from neck_sim.simulation import ModelOptions, NeckModel
    protocol = Protocol('one_step', 'full', 0.2,
                        [Step('extension_50', 1.0, direction='extension', fraction=0.5)])
    static_models = {'paper': StaticModel.load(STATIC_MODEL_FILES['paper'])}
    models = {'vertical_free': NeckModel(ModelOptions(fixture='vertical_free'))}
    row = design_tradeoff.evaluate(('paper', 'vertical_free', 0.01, 'Table 1'), protocol,
                                   static_models, models, progress=None)
    results, _ = static_dynamic.run_protocol(protocol, static_models['paper'],
                                             fixture='vertical_free',
                                             neck_model=models['vertical_free'], progress=None)
    assert row['max_deviation_percent'] == row['mean_deviation_percent'] == (
        100 * results[0]['figures']['relative_deviation'])
    strength = design_tradeoff.strength(static_models['paper'], 0.01)
    assert row['mvc_flexion'] == strength['flexion'][0]
    assert row['reduction_extension_percent'] == 100 * (1 - strength['extension'][0]
                                                        / strength['extension'][1])
    # A tighter band can only lower the strength.
    tighter = design_tradeoff.strength(static_models['paper'], 0.001)
    assert all(tighter[d][0] <= strength[d][0] + 1e-6 for d in strength)
    path = design_tradeoff.write([row, dict(row, band_percent=0.1, mvc_in_range=False)],
                                 tmp_path)
    text = path.read_text()
    assert '| paper | vertical_free | 1 % | Table 1 |' in text
    assert '| paper | vertical_free | 0.1 % | Table 1 |' in text
    assert text.count('| yes |') == int(row['mvc_in_range'])
    assert (tmp_path / 'tradeoff.csv').is_file()
    # An allocator study (caps) keeps the dynamic model and caps both the run and the MVC.
    capped = design_tradeoff.evaluate(('paper', 'vertical_free', 0.01, 'scapular muscles off'),
                                      protocol, static_models, models, progress=None)
    off = design_tradeoff.strength(static_models['paper'], 0.01, {'scapular': 0.0})
    assert capped['mvc_extension'] == off['extension'][0] < strength['extension'][0]
    results, _ = static_dynamic.run_protocol(protocol, static_models['paper'],
                                             fixture='vertical_free',
                                             neck_model=models['vertical_free'], progress=None,
                                             caps={'scapular': 0.0})
    assert capped['max_deviation_percent'] == 100 * results[0]['figures']['relative_deviation']
    assert capped['max_deviation_percent'] != row['max_deviation_percent']


def test_caps_are_checked_before_the_run(tmp_path, capsys):
    """--caps with an unknown group or a bad value: exit 2 at once, the reason named."""
    for caps, message in ((['shoulders:0'], "unknown muscle group 'shoulders'"),
                          (['scapular:2'], 'must be in [0, 1]'),
                          (['scapular'], "is not 'group:value'")):
        assert static_dynamic.main(['--caps', *caps, '--out', str(tmp_path)]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / 'report.md').exists()


def test_each_shipped_report_is_its_configurations_default_folder():
    """`static_dynamic` without --out rewrites the shipped report of its model and fixture."""
    folders = sorted((static_dynamic.REPO / 'docs' / 'verification').glob('static_dynamic*'))
    assert len(folders) == 4
    for folder in folders:
        header = (folder / 'report.md').read_text()
        model, fixture = re.search(r'Static model: (\w+)\. Fixture: (\w+)\.', header).groups()
        assert static_dynamic.default_report_folder(model, fixture) == folder


def test_at_neutral_the_dynamic_equations_meet_the_request():
    """
    The atlas static model balances all 24 rotational rows: at neutral, the dynamic model's.

    With its activations for a load, the fixture load the dynamic model's rotational
    equations imply at the neutral posture (no deformation) is the request to within a few
    per cent (the band and the ICR-to-hinge offsets); a sign or frame error would give
    about 200 %. The deformation is what the steady state adds on top.
    """
    from neck_muscle_allocator.allocator import MuscleAllocator
    from neck_muscle_allocator.static_model import STATIC_MODEL_FILES
    from neck_sim.simulation import ModelOptions, NeckModel
    from neck_sim.stability import neutral_fixture_load
    model = StaticModel.load(STATIC_MODEL_FILES['atlas'])
    allocator = MuscleAllocator(model, 'full')
    neck = NeckModel(ModelOptions(fixture='vertical_free'))
    for direction in ('extension', 'flexion', 'axial_rotation_left'):
        requested = allocator.unit_direction(direction) * 0.5 * allocator.mvc(direction)[0]
        answer = allocator.allocate(requested[:3], requested[3:])
        neutral = neutral_fixture_load(neck, answer.activation, 'vertical_free')
        assert neutral[2] == 0.0  # the carriage takes no vertical force
        figures = validation.compare(requested, requested, neutral)
        assert figures['relative_deviation'] < 0.03, (direction, neutral, requested)


def test_lower_facets_open_study_changes_only_the_lower_facets():
    """The 'lower facets open 3 mm' study: C2-T1 facets at 3 mm, every other contact as is."""
    import numpy as np
    from neck_bringup import design_tradeoff
    from neck_sim.simulation import NeckModel, ModelOptions
    model = NeckModel(ModelOptions(fixture='vertical_free'))
    neck, static = design_tradeoff.disc_variant('atlas', 'vertical_free',
                                                'lower facets open 3 mm')
    names = [facet.name for facet in neck.tables.facets]
    lower = np.array(['_facet_' in name for name in names])
    assert lower.sum() == 12  # T1-C7 ... C3-C2, both sides
    assert np.all(neck.facet_gap[lower] == 0.003)
    assert np.array_equal(neck.facet_gap[~lower], model.facet_gap[~lower])
    assert np.all(model.facet_gap[lower] == 0.0005)
    assert len(static.muscle_names) == 258
