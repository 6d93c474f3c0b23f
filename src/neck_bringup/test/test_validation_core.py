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
    ('steps: [{label: a, hold: -1, force: [1, 0, 0]}]', 'hold must be > 0'),
    ('steps: [{label: a, force: [1, 0]}]', 'list of 3 numbers'),
    ('steps: [{label: a, hold: 1}]', 'needs a direction'),
    ('steps: [{label: a, direction: flexion, fraction: 50}]', 'fraction'),
    ('steps: [{label: a, force: [1, 0, 0], burst: 0}]', 'burst'),
    ('steps: []', 'no steps'),
    ('[unclosed', 'not valid YAML'),
])
def test_bad_protocols_name_the_step(tmp_path, text, message):
    """Malformed protocol files raise ProtocolError with the step and the reason."""
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(experiment.ProtocolError, match=message):
        experiment.load_protocol(path)
    with pytest.raises(experiment.ProtocolError, match='not found'):
        experiment.load_protocol(tmp_path / 'missing.yaml')
