"""The dynamic model: stepping, equilibrium, determinism, bad input and blow-up detection."""

import mujoco
from neck_sim.checks import InputError
from neck_sim.simulation import ModelOptions, NeckModel, NeckSimulation, SimulationError
import numpy as np
import pytest


@pytest.fixture(scope='module')
def neck():
    """Build the default model (no meshes: they only matter for display)."""
    return NeckModel()


def test_two_seconds_active_without_warnings(neck):
    """2 s with gravity and every muscle at 5 %: finite state and zero MuJoCo warnings."""
    sim = NeckSimulation(neck)
    sim.set_activation(np.full(258, 0.05))
    sim.run(2.0)
    assert sim.time == pytest.approx(2.0)
    assert np.all(np.isfinite(sim.data.qpos)) and np.all(np.isfinite(sim.data.qvel))
    assert all(w.number == 0 for w in sim.data.warning), [w.number for w in sim.data.warning]
    assert np.all(sim.muscle_force > 0)


def test_gravity_equilibrium_with_the_skull_free(neck):
    """
    With the skull free and no muscle activity, the passive spine holds the head.

    The state settles (velocities below 1e-3) in a flexed posture: gravity's moment about
    each joint is balanced by the disc, ligament and facet laws and passive muscle force.
    """
    sim = NeckSimulation(neck)
    sim.run(6.0)
    assert np.abs(sim.data.qvel).max() < 1e-3
    flexion = np.degrees(sim.joint_rotations()[:, 1])
    assert np.all(flexion > 0)  # the head's mass centre is anterior: it flexes every joint
    mujoco.mj_forward(sim.model, sim.data)
    residual = sim.data.qacc
    assert np.abs(residual).max() < 1e-2


def test_stepping_is_deterministic(neck):
    """Two runs from reset with the same activations give bit-identical states."""
    states = []
    for _ in range(2):
        sim = NeckSimulation(neck)
        sim.set_activation(np.linspace(0.0, 0.3, 258))
        sim.run(0.25)
        states.append(sim.data.qpos.copy())
    assert states[0].tobytes() == states[1].tobytes()


@pytest.mark.parametrize('bad', [np.zeros(257), np.full(258, np.nan), np.full(258, 1.5),
                                 np.full(258, -0.1)])
def test_bad_activation_is_refused_without_touching_state(neck, bad):
    """Wrong length, NaN or out-of-range activations raise InputError; nothing changes."""
    sim = NeckSimulation(neck)
    sim.set_activation(np.full(258, 0.1))
    sim.run(0.05)
    before = (sim.data.qpos.copy(), sim.data.qvel.copy(), sim.activation.copy(), sim.time)
    with pytest.raises(InputError):
        sim.set_activation(bad)
    assert sim.data.qpos.tobytes() == before[0].tobytes()
    assert sim.data.qvel.tobytes() == before[1].tobytes()
    assert sim.activation.tobytes() == before[2].tobytes()
    assert sim.time == before[3]


def test_blow_up_is_reported_with_time_and_dof():
    """A far too large explicit timestep diverges; the error names the time and a DOF."""
    neck = NeckModel(ModelOptions(timestep=0.02, integrator='Euler'))
    neck.model.dof_damping[:] = 0.0
    sim = NeckSimulation(neck)
    sim.set_activation(np.full(258, 1.0))
    with pytest.raises(SimulationError) as error:
        sim.run(5.0)
    assert error.value.time is not None and error.value.time < 5.0
    assert error.value.dof in neck.dof_names
    assert f'{error.value.time:.6f}' in str(error.value)


def test_fixture_reports_the_applied_load(neck):
    """Isometric mode: a pure moment added on the skull appears at the fixture (2 %)."""
    sim = NeckSimulation(neck)
    sim.set_fixture(True)
    sim.muscles_enabled = False
    sim.run(0.5)
    _, moment_before = sim.fixture_wrench()
    sim.external_moment = np.array([0.0, 2.0, 0.0])
    sim.run(0.5)
    force, moment = sim.fixture_wrench()
    # The neck takes a small share of the applied moment through its deformation.
    assert moment[1] - moment_before[1] == pytest.approx(2.0, rel=0.02)
    assert force[2] < 0  # the head presses down on the fixture under gravity


def test_time_stamps_round_in_nanoseconds():
    """1.9999999999 s is stamped 2 s (not 1 s + 0 ns): stamps never run backwards."""
    from neck_sim.sim_node import to_time
    stamp = to_time(1.9999999999)
    assert (stamp.sec, stamp.nanosec) == (2, 0)
    stamps = [to_time(k * 0.01) for k in range(1000)]
    values = [s.sec + 1e-9 * s.nanosec for s in stamps]
    assert all(b > a for a, b in zip(values, values[1:]))


@pytest.mark.parametrize('fixed', [True, False])
def test_dense_implicit_step_is_mujocos_implicitfast(fixed):
    """
    The project's dense implicit solve takes MuJoCo's implicitfast step (to rounding).

    Reference: the same per-step damping written into the model for MuJoCo's own
    implicitfast (ModelOptions(implicit_solve='mujoco')). Uneven activations, an external
    moment and the muscles switched off part way exercise every force term.
    """
    rng = np.random.default_rng(7)
    activation = rng.uniform(0.0, 0.6, 258)
    states = []
    for solve in ('dense', 'mujoco'):
        sim = NeckSimulation(NeckModel(ModelOptions(implicit_solve=solve)))
        sim.set_fixture(fixed)
        sim.set_activation(activation)
        sim.external_moment = np.array([0.3, -0.5, 0.2])
        sim.run(0.2)
        sim.muscles_enabled = False
        sim.run(0.05)
        states.append((sim.data.qpos.copy(), sim.data.qvel.copy(), sim.fixture_wrench()))
    (qpos, qvel, (force, moment)), (qpos_ref, qvel_ref, (force_ref, moment_ref)) = states
    assert np.abs(qpos - qpos_ref).max() < 1e-10
    assert np.abs(qvel - qvel_ref).max() < 1e-7
    assert np.abs(force - force_ref).max() < 1e-6 * max(1.0, np.abs(force_ref).max())
    assert np.abs(moment - moment_ref).max() < 1e-6 * max(1.0, np.abs(moment_ref).max())
    assert np.abs(qvel_ref).max() > 1e-3  # a moving state, not a trivial rest


def test_unknown_implicit_solve_is_refused():
    """A misspelt ModelOptions.implicit_solve is a clear error, not a silent default."""
    with pytest.raises(ValueError, match='implicit_solve'):
        NeckModel(ModelOptions(implicit_solve='sparse'))
