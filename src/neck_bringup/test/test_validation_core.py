"""Pure cores of the validator and the experiment runner: steady state, deviations, protocols."""

from neck_bringup import experiment, validation
import numpy as np
import pytest


def test_steady_state_detected_after_the_window():
    """A first-order settle: settled once the last 0.1 s stay in the band, not before."""
    detector = validation.SteadyStateDetector(window=0.1, max_wait=1.0)
    detector.restart(0.0)
    result = None
    for k in range(1, 200):
        t = 0.01 * k
        load = np.array([100.0 * (1 - np.exp(-t / 0.05)), 0, 0, 0, 0, 0])
        result = detector.add(t, load)
        if result:
            break
    assert result.settled
    assert 0.1 <= result.settling_time < 0.6
    assert result.load[0] == pytest.approx(100.0, rel=0.01)
    assert not detector.waiting


def test_unsettled_after_max_wait():
    """An oscillating load is reported unsettled at max_wait, with the window mean."""
    detector = validation.SteadyStateDetector(window=0.1, max_wait=0.5)
    detector.restart(1.0)
    result = None
    for k in range(1, 100):
        t = 1.0 + 0.01 * k
        result = detector.add(t, np.array([50.0 + 10 * np.sin(60 * t), 0, 0, 0, 0, 0]))
        if result:
            break
    assert not result.settled
    assert result.settling_time == pytest.approx(0.5, abs=0.011)


def test_compare_along_the_request():
    """Relative deviation along the requested direction; vector parts separately."""
    figures = validation.compare([100, 0, 0, 0, 0, 0], [100, 0, 0, 0, 0, 0],
                                 [90, 5, -300, 0, 2, 0])
    assert figures['relative_deviation'] == pytest.approx(0.1)
    assert figures['relative_force_deviation'] == pytest.approx(np.linalg.norm([10, 5, 300])
                                                                / 100)
    assert np.isnan(figures['relative_moment_deviation'])
    np.testing.assert_allclose(validation.static_model_load([10, 0, 0, 0, 0, 1], 0.5),
                               [5, 0, 0, 0, 0, 0.5])


def test_protocol_expansion_and_shipped_protocols(tmp_path):
    """The paper's protocol has 20 steps; every shipped protocol loads."""
    import pathlib
    config = pathlib.Path(__file__).resolve().parents[3] / 'config' / 'protocols'
    paper = experiment.load_protocol(config / 'paper.yaml')
    assert len(paper.steps) == 20 and paper.variant == 'full'
    assert {s.fraction for s in paper.steps} == {1.0, 0.5}
    for path in config.glob('*.yaml'):
        assert experiment.load_protocol(path).steps


@pytest.mark.parametrize('text, message', [
    ('steps: [{label: a, hold: -1, force: [1, 0, 0]}]', r'step 1 \(a\): hold must be in'),
    ('steps: [{label: a, hold: .nan, force: [1, 0, 0]}]', r'\(a\): hold must be in'),
    ('steps: [{label: a, hold: .inf, force: [1, 0, 0]}]', r'\(a\): hold must be in'),
    ('steps: [{label: a, hold: x, force: [1, 0, 0]}]', r'\(a\): hold must be a number'),
    ('steps: [{label: a, hold: true, force: [1, 0, 0]}]', r'\(a\): hold must be a number'),
    ('steps: [{label: a, hold: [1], force: [1, 0, 0]}]', r'\(a\): hold must be a number'),
    ('steps: [{label: a, force: [1, 0]}]', 'list of 3 numbers'),
    ('steps: [{label: a, force: 5}]', 'list of 3 numbers'),
    ('steps: [{label: a, force: [1, x, 0]}]', 'force must be numbers'),
    ('steps: [{label: a, moment: [1, 0, 0, 0]}]', 'moment must be a list of 3'),
    ('steps: [{label: a, hold: 1}]', 'needs a direction'),
    ('steps: [{label: a, direction: flexion, fraction: 50}]', r'\(a\): fraction must be in'),
    ('steps: [{label: a, direction: flexion, fraction: x}]', 'fraction must be a number'),
    ('steps: [{label: a, direction: flexon}]', "unknown direction 'flexon'"),
    ('steps: [{label: a, direction: flexion, force: [1, 0, 0]}]', 'not both'),
    ('steps: [{label: a, force: [1, 0, 0], burst: 0}]', 'burst must be in'),
    ('steps: [{label: a, force: [1, 0, 0], burst: 1.5}]', 'burst must be a whole number'),
    ('steps: [{label: a, force: [1, 0, 0], burst: x}]', 'burst must be a number'),
    ('steps: [{label: a, bad_activations: -3}]', 'bad_activations must be in'),
    ('steps: [{label: a, force: [1, 0, 0], frobnicate: 1}]', 'unknown field'),
    ('steps: [{label: "", force: [1, 0, 0]}]', 'label must be 1 to'),
    ('steps: [{label: [a], force: [1, 0, 0]}]', 'label must be text'),
    ('steps: [5]', 'step 1: expected a mapping'),
    ('steps: {a: 1}', 'steps must be a list'),
    ('steps: []', 'no steps'),
    ('steps: [{force: [1, 0, 0]}]\nsettle: -1', 'settle must be in'),
    ('steps: [{force: [1, 0, 0]}]\nvariant: half', "unknown variant 'half'"),
    ('steps: [{force: [1, 0, 0]}]\nstepz: []', 'unknown field'),
    ('expand: {directions: flexion}', 'must be lists'),
    ('expand: {directions: [flexon], fractions: [1.0]}', "unknown direction 'flexon'"),
    ('expand: [1]', 'expand must be a mapping'),
    ('[unclosed', 'not valid YAML'),
    ('- just a list', 'expected a mapping'),
])
def test_bad_protocols_name_the_step(tmp_path, text, message):
    """Malformed protocol files raise ProtocolError with the step and the reason."""
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(experiment.ProtocolError, match=message):
        experiment.load_protocol(path)
    with pytest.raises(experiment.ProtocolError, match='not found'):
        experiment.load_protocol(tmp_path / 'missing.yaml')


@pytest.mark.parametrize('previous, now, refused', [
    (None, 0.0, ''), (1.0, 1.01, ''), (1.0, 1.0, ''),
    (1.0, 0.99, 'backwards'), (1.0, 2.0**31 - 1, 'jumped forward'),
    (1.0, float('nan'), 'not finite'), (None, float('inf'), 'not finite'),
])
def test_clock_jumps_are_refused(previous, now, refused):
    """/clock readings that go backwards, jump ahead or are not finite get a reason."""
    reason = experiment.clock_jump(previous, now)
    assert (refused in reason) if refused else reason == ''
