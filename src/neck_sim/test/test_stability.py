"""Curved muscle paths, the two head fixtures and the stability of the held neck."""

from neck_sim import segmentation
from neck_sim.simulation import ModelOptions, NeckModel, NeckSimulation
from neck_sim.stability import held_relaxation, held_stability
import numpy as np
import pytest


@pytest.fixture(scope='module')
def vertical_free():
    """Return the model whose fixture slides freely along z."""
    return NeckModel(ModelOptions(fixture='vertical_free'))


def test_follower_via_points_keep_the_neutral_paths():
    """Via points lie on the neutral lines: every path keeps its length, and they exist."""
    anatomy = segmentation.Anatomy()
    added = 0
    for muscle, segment, points, _, _ in segmentation.segment_pcsa(anatomy):
        curved = segmentation.follower_path(points, anatomy)
        added += len(curved) - len(points)

        def length(path):
            world = np.array([point for _, point in path])
            return np.linalg.norm(np.diff(world, axis=0), axis=1).sum()
        assert length(curved) == pytest.approx(length(points), rel=1e-12), (muscle, segment)
        bodies = [segmentation.CHAIN.index(body) for body, _ in curved]
        assert bodies == sorted(bodies) or bodies == sorted(bodies, reverse=True), segment
    assert added > 200  # multi-joint segments get a point on each vertebra they span


def test_relaxed_neck_is_stable_in_both_fixtures(vertical_free):
    """With no activation the held neck has no buckling mode."""
    for neck, fixture in ((NeckModel(), 'rigid'), (vertical_free, 'vertical_free')):
        result = held_stability(neck, np.zeros(neck.n_muscles), fixture)
        assert result.unstable_modes == 0, (fixture, result.eigenvalues[:3])
        assert result.eigenvalues.size == 48 - (6 if fixture == 'rigid' else 5)


def test_vertical_free_fixture_takes_no_vertical_load(vertical_free):
    """The carriage passes the head weight to the spine; the weld alone would take part."""
    loads = {}
    for fixture, neck in (('rigid', NeckModel()), ('vertical_free', vertical_free)):
        sim = NeckSimulation(neck)
        sim.set_fixture(True)
        sim.external_moment = np.array([0.0, 1.0, 0.0])  # a flexion moment for Fx, My
        sim.run(0.5)
        loads[fixture] = np.concatenate(sim.fixture_wrench())
    assert abs(loads['vertical_free'][2]) < 0.05
    assert abs(loads['rigid'][2]) > 1.0
    assert abs(loads['vertical_free'][4]) > 0.5  # the moment is still held


def test_unknown_fixture_is_refused():
    """A misspelt fixture names the choices."""
    with pytest.raises(Exception, match='rigid'):
        NeckModel(ModelOptions(fixture='welded'))


def test_upper_joints_carry_axial_load(vertical_free):
    """300 N of head compression shortens each upper joint by less than 1 mm, as a disc."""
    sim = NeckSimulation(vertical_free)
    sim.set_fixture(True)
    sim.data.xfrc_applied[vertical_free.skull_id, 2] = -300.0
    sim.run(0.5)
    axial = sim.data.qpos[vertical_free.neck_dofs].reshape(8, 6)[:, 2]
    assert np.all(axial > -1e-3), np.round(axial * 1e3, 2)


def test_relaxation_time_is_the_simulated_decay():
    """
    The slowest relaxation time of the held neck is how slowly the simulation settles.

    Relaxed neck, skull welded, settled under gravity; displaced a little along the slowest
    mode of K v = lambda C v and released: the displacement decays as exp(-t / tau) with the
    predicted tau (measured between 0.2 and 1 s, when the faster modes are gone).
    """
    import scipy.linalg
    from neck_sim import stability
    neck = NeckModel()
    sim = NeckSimulation(neck)
    sim.set_fixture(True)
    rest = np.zeros(neck.n_muscles)
    sim.set_activation(rest)
    # 8 s: the slowest mode (the atlas pitching between skull and C2, 0.73 s) is one gravity
    # excites; after 3 s its remainder was as large as the 1e-3 displacement below.
    sim.run(8.0)
    equilibrium = sim.data.qpos.copy()
    result = held_relaxation(neck, rest, equilibrium, 'rigid')
    assert result.unstable_modes == 0 and result.times.size == 42
    motions = stability._held_motions(neck, equilibrium, 'rigid')
    stiffness = motions.T @ stability.neutral_stiffness(neck, rest, equilibrium,
                                                        held=True) @ motions
    damping = motions.T @ stability.damping_at_rest(neck, rest, equilibrium) @ motions
    rates, vectors = scipy.linalg.eigh(stiffness, damping)
    assert 1.0 / rates[0] == pytest.approx(result.times[0])
    mode = motions @ vectors[:, 0]
    sim.data.qpos[:48] = equilibrium[:48] + 1e-3 * mode / np.abs(mode).max()
    sim.data.qvel[:] = 0.0
    inverse = np.linalg.pinv(motions)
    times, amplitudes = [], []
    for _ in range(40):
        sim.run(0.025)
        times.append(sim.time)
        modal = vectors.T @ damping @ (inverse @ (sim.data.qpos[:48] - equilibrium[:48]))
        amplitudes.append(abs(modal[0]))
    times = np.array(times) - times[0]
    late = times > 0.2
    measured = -1.0 / np.polyfit(times[late], np.log(np.array(amplitudes)[late]), 1)[0]
    assert measured == pytest.approx(result.times[0], rel=0.05)
