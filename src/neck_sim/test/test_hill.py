"""The Hill curves of de Bruijn et al. 2016 Eqs. 1-7 against values computed by hand."""

import math

from neck_sim import hill
import numpy as np
import pytest


def test_force_length_hand_values():
    """f_L(1) = 1, f_L(1 + S_k) = e^-1, f_L(l_0 / l_opt) = exp(-((1/1.05 - 1) / 0.54)^2)."""
    values = hill.force_length(np.array([1.0, 1.54, 0.46, 1.0 / 1.05]))
    expected = [1.0, math.exp(-1.0), math.exp(-1.0), 0.9922540]
    np.testing.assert_allclose(values, expected, rtol=1e-6)


def test_force_velocity_hand_values():
    """Zero below -v_max, (1+v)/(1-v/0.25) shortening, rising to CE_ml = 1.5 lengthening."""
    v_r = np.array([-2.0, -1.0, -0.5, 0.0, 0.075, 1e9])
    expected = [0.0, 0.0, 0.5 / 3.0, 1.0, 2.5 / 2.0, 1.5]
    np.testing.assert_allclose(hill.force_velocity(v_r), expected, rtol=1e-6, atol=1e-12)


def test_force_velocity_is_continuous_at_zero():
    """Both branches give 1 at v_r = 0 and approach it from either side."""
    eps = 1e-9
    values = hill.force_velocity(np.array([-eps, 0.0, eps]))
    np.testing.assert_allclose(values, 1.0, atol=1e-7)


def test_passive_hand_values():
    """f_P = k eps / (1 - eps / a): 0 for eps <= 0, k * 0.35 / 0.5 at eps = 0.35."""
    values = hill.passive_stress_factor(np.array([0.9, 1.0, 1.35]))
    np.testing.assert_allclose(values, [0.0, 0.0, 3.34e4 * 0.35 / 0.5], rtol=1e-12)


def test_passive_stays_finite_and_positive_past_the_asymptote():
    """Beyond eps = a the force is large and positive, never negative or infinite."""
    values = hill.passive_stress_factor(np.array([1.7, 2.5]))
    assert np.all(np.isfinite(values)) and np.all(values > 1e9)


def test_muscle_set_forces_by_hand():
    """One segment of 1 cm^2 at l_opt, isometric, x = 0.5: F_CE = 0.5 * 70 N, no passive."""
    muscles = hill.MuscleSet(pcsa=[1e-4, 2e-4], neutral_length=[0.1, 0.2])
    lengths = muscles.optimum_length
    total, active, passive = muscles.forces(np.array([0.5, 1.0]), lengths, np.zeros(2))
    np.testing.assert_allclose(active, [35.0, 140.0])
    np.testing.assert_allclose(passive, 0.0)
    np.testing.assert_allclose(total, active)


def test_no_passive_force_in_neutral():
    """l_opt = 1.05 l_0, so F_PE = 0 at the neutral length (spec section 3)."""
    muscles = hill.MuscleSet(pcsa=[3e-4], neutral_length=[0.12])
    _, _, passive = muscles.forces(np.zeros(1), muscles.neutral_length, np.zeros(1))
    assert passive[0] == 0.0
    np.testing.assert_allclose(muscles.isometric_neutral_force(), 70e4 * 3e-4 * 0.9922540,
                               rtol=1e-6)


def test_velocity_scaling_uses_six_optimum_lengths_per_second():
    """Shortening at v_max (6 l_opt / s) gives zero active force."""
    muscles = hill.MuscleSet(pcsa=[1e-4], neutral_length=[0.1])
    velocity = -6.0 * muscles.optimum_length
    _, active, _ = muscles.forces(np.ones(1), muscles.optimum_length, velocity)
    assert active[0] == pytest.approx(0.0, abs=1e-12)


def test_bad_constants_are_refused():
    """Negative PCSA or mismatched arrays raise ValueError."""
    with pytest.raises(ValueError):
        hill.MuscleSet(pcsa=[-1e-4], neutral_length=[0.1])
    with pytest.raises(ValueError):
        hill.MuscleSet(pcsa=[1e-4, 1e-4], neutral_length=[0.1])


def test_activation_dynamics_stays_in_bounds_and_converges():
    """The exponential update never leaves [0, 1] and reaches the excitation."""
    activation = np.array([0.0, 1.0])
    for _ in range(1000):
        activation = hill.first_order_activation(activation, np.array([1.0, 0.0]), dt=0.01)
        assert np.all((activation >= 0.0) & (activation <= 1.0))
    np.testing.assert_allclose(activation, [1.0, 0.0], atol=1e-6)


def test_force_velocity_slope_matches_finite_differences():
    """Check d f_H / d v_r: (1 + 1/CE_sh) at 0-, (CE_ml - 1)/CE_shl at 0+, 0 below -1."""
    v_r = np.array([-0.7, -0.2, 0.05, 0.4])
    h = 1e-7
    numeric = (hill.force_velocity(v_r + h) - hill.force_velocity(v_r - h)) / (2 * h)
    np.testing.assert_allclose(hill.force_velocity_slope(v_r), numeric, rtol=1e-6)
    assert hill.force_velocity_slope(np.array([-1e-12]))[0] == pytest.approx(5.0)
    assert hill.force_velocity_slope(np.array([1e-12]))[0] == pytest.approx(0.5 / 0.075)
    assert hill.force_velocity_slope(np.array([-1.5]))[0] == 0.0


def test_short_range_stiffness_is_a_spring_about_the_neutral_length():
    """
    The study's short-range stiffness: none at l_0, slope q F_0 / l_0, held beyond its range.

    Without it (q = 0, de Bruijn's law) the forces are the plain Hill law's.
    """
    plain = hill.MuscleSet(pcsa=[2e-4], neutral_length=[0.1])
    stiff = hill.MuscleSet(pcsa=[2e-4], neutral_length=[0.1], short_range_stiffness=10.0)
    a, v = np.array([0.5]), np.zeros(1)
    assert stiff.forces(a, np.array([0.1]), v)[0] == pytest.approx(
        plain.forces(a, np.array([0.1]), v)[0])
    slope = 10.0 * 0.5 * plain.isometric_neutral_force()[0] / 0.1
    dl = 1e-4
    extra = stiff.forces(a, np.array([0.1 + dl]), v)[0] - plain.forces(
        a, np.array([0.1 + dl]), v)[0]
    assert extra[0] == pytest.approx(slope * dl, rel=1e-9)
    assert stiff.short_range_terms(a, np.array([0.1 + dl]))[1][0] == pytest.approx(slope)
    beyond = 0.1 + 0.05  # past 2 % of l_opt: the spring's force is held, its slope is 0
    force, stiffness = stiff.short_range_terms(a, np.array([beyond]))
    assert force[0] == pytest.approx(slope * hill.SHORT_RANGE * 0.105)
    assert stiffness[0] == 0.0
    np.testing.assert_array_equal(plain.short_range_terms(a, np.array([0.12]))[0], [0.0])
    with pytest.raises(ValueError):
        hill.MuscleSet(pcsa=[2e-4], neutral_length=[0.1], short_range_stiffness=-1.0)
