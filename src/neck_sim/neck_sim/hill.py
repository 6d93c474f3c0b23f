"""
Hill-type muscle model of de Bruijn et al. 2016 (Multibody Syst Dyn 36:339), Eqs. 1-7, Table 2.

    F_m  = F_CE + F_PE
    F_CE = x * sigma_max * PCSA * f_H(v_r) * f_L(l_r)
    F_PE = PCSA * f_P(l_r)
    l_r  = l / l_opt,  v_r = v / v_max   (v: lengthening velocity, v_max = 6 l_opt / s)

All functions take and return numpy arrays over the segments (vectorized: one call per step
for all 258 segments, no Python loop). SI units: lengths in m, velocities in m/s, PCSA in m^2,
stresses in Pa, forces in N (positive = tension).
"""

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class HillParameters:
    """Table 2 of de Bruijn et al. 2016 (values in SI units)."""

    sigma_max: float = 70.0e4        # [Pa] maximal isometric stress, 70 N/cm^2
    optimum_length_ratio: float = 1.05  # l_opt = 1.05 l_0
    vmax_per_lopt: float = 6.0       # [1/s] v_max = 6 l_opt per second
    ce_sh: float = 0.25              # force-velocity shape, shortening
    ce_shl: float = 0.075            # force-velocity shape, lengthening
    ce_ml: float = 1.5               # maximal relative force when lengthening
    s_k: float = 0.54                # active force-length width
    passive_k: float = 3.34e4        # [Pa] passive stiffness, 3.34 N/cm^2
    passive_a: float = 0.7           # passive asymptote (strain)


TABLE2 = HillParameters()
# Range of the optional short-range stiffness, a fraction of l_opt (estimate: the elastic
# limit of the cross-bridges is of the order of 1 % of the fibre length).
SHORT_RANGE = 0.02


def force_length(l_r, params=TABLE2):
    """Active force-length factor f_L(l_r) = exp(-((l_r - 1) / S_k)^2) [-]."""
    return np.exp(-np.square((np.asarray(l_r, dtype=float) - 1.0) / params.s_k))


def force_velocity(v_r, params=TABLE2):
    """
    Force-velocity factor f_H(v_r) [-]; v_r is lengthening velocity / v_max.

    0 below -1 (faster shortening than v_max), hyperbolic in shortening, and rising towards
    CE_ml when lengthening. Continuous at 0 (f_H = 1) and at -1 (f_H = 0).
    """
    return force_velocity_and_slope(v_r, params)[0]


def force_velocity_slope(v_r, params=TABLE2):
    """Return d f_H / d v_r [-] (>= 0): the muscle's damping per unit of v_max."""
    return force_velocity_and_slope(v_r, params)[1]


def force_velocity_and_slope(v_r, params=TABLE2):
    """
    Return force_velocity(v_r) and force_velocity_slope(v_r) [-] from one evaluation.

    Both branches have the form f = (1 + n v_r) / (1 + c v_r), slope (n - c) / (1 + c v_r)^2:
    shortening n = 1, c = -1 / CE_sh; lengthening n = CE_ml / CE_shl, c = 1 / CE_shl. Below
    v_r = -1 the shortening branch is negative, so clipping at 0 gives the law's 0 there.
    """
    v_r = np.asarray(v_r, dtype=float)
    p = params
    shortening = v_r <= 0.0
    numerator = np.where(shortening, 1.0, p.ce_ml / p.ce_shl)
    denominator_slope = np.where(shortening, -1.0 / p.ce_sh, 1.0 / p.ce_shl)
    denominator = 1.0 + denominator_slope * v_r
    factor = np.maximum((1.0 + numerator * v_r) / denominator, 0.0)
    slope = (numerator - denominator_slope) / np.square(denominator) * (v_r >= -1.0)
    return factor, slope


def passive_stress_factor(l_r, params=TABLE2):
    """
    Passive element f_P(l_r) = k * eps / (1 - eps / a) for eps = l_r - 1 > 0, else 0 [Pa].

    The curve has an asymptote at eps = a; strains at or beyond it are clipped just below a,
    which keeps the force finite (and very large) instead of changing sign.
    """
    # Strains <= 0 clip to 0, where the curve is 0: no separate branch is needed.
    eps = np.minimum(np.maximum(np.asarray(l_r, dtype=float) - 1.0, 0.0),
                     params.passive_a * (1.0 - 1e-6))
    return params.passive_k * eps / (1.0 - eps / params.passive_a)


class MuscleSet:
    """The Hill law of a fixed set of segments; evaluate forces from lengths and velocities."""

    def __init__(self, pcsa, neutral_length, params=TABLE2, short_range_stiffness=0.0,
                 short_range=SHORT_RANGE):
        """
        Store per-segment constants.

        pcsa: physiological cross-sectional areas [m^2]; neutral_length: l_0, the segment
        path length in the neutral posture [m]. l_opt = 1.05 l_0, v_max = 6 l_opt / s.
        short_range_stiffness: q [-] of an optional short-range stiffness about l_0 (a study,
        not de Bruijn's law; 0 = none): the active force changes by q F_0 / l_0 per metre of
        stretch within +-short_range l_opt of l_0 (F_0: the active isometric force at l_0),
        the form k = q F / L of the spinal-stability literature (Bergmark 1989; Cholewicki
        and McGill 1996, who used q of about 10 to 40).
        """
        self.params = params
        self.pcsa = np.asarray(pcsa, dtype=float)
        self.neutral_length = np.asarray(neutral_length, dtype=float)
        if self.pcsa.shape != self.neutral_length.shape or self.pcsa.ndim != 1:
            raise ValueError('pcsa and neutral_length must be 1-D arrays of equal length')
        if np.any(self.pcsa <= 0) or np.any(self.neutral_length <= 0):
            raise ValueError('pcsa and neutral_length must be positive')
        self.optimum_length = params.optimum_length_ratio * self.neutral_length
        self.max_velocity = params.vmax_per_lopt * self.optimum_length
        self.max_active_force = params.sigma_max * self.pcsa
        if not (np.isfinite(short_range_stiffness) and short_range_stiffness >= 0
                and np.isfinite(short_range) and short_range > 0):
            raise ValueError('short_range_stiffness must be >= 0 and short_range > 0')
        self.short_range_stiffness = float(short_range_stiffness)
        # [N/m per unit activation] and [m]: the short-range spring about l_0.
        self._short_range_slope = (self.short_range_stiffness * self.isometric_neutral_force()
                                   / self.neutral_length)
        self._short_range = short_range * self.optimum_length

    def short_range_terms(self, activation, length):
        """
        Return the short-range force [N] and its stiffness d/dl [N/m] (zeros when q = 0).

        A spring of activation * q F_0 / l_0 about l_0, its force held at the range's ends.
        """
        if not self.short_range_stiffness:
            return np.zeros_like(self.pcsa), np.zeros_like(self.pcsa)
        slope = activation * self._short_range_slope
        stretch = length - self.neutral_length
        inside = np.abs(stretch) < self._short_range
        return (slope * np.clip(stretch, -self._short_range, self._short_range),
                slope * inside)

    def forces(self, activation, length, velocity):
        """
        Return (F_m, F_CE, F_PE) [N] for activations [-], lengths [m], velocities [m/s].

        velocity is the lengthening rate dl/dt (negative when shortening).
        """
        l_r = length / self.optimum_length
        v_r = velocity / self.max_velocity
        f_ce = (activation * self.max_active_force * force_velocity(v_r, self.params)
                * force_length(l_r, self.params))
        if self.short_range_stiffness:
            f_ce = f_ce + self.short_range_terms(activation, length)[0]
        f_pe = self.pcsa * passive_stress_factor(l_r, self.params)
        return f_ce + f_pe, f_ce, f_pe

    def force_and_damping(self, activation, length, velocity):
        """
        Return F_m [N] and dF_CE/d(velocity) [N s/m] from one evaluation (the hot path).

        Each equal to forces(...)[0] and damping(...) to rounding.
        """
        l_r = length / self.optimum_length
        v_r = velocity / self.max_velocity
        active = activation * self.max_active_force * force_length(l_r, self.params)
        factor, slope = force_velocity_and_slope(v_r, self.params)
        force = active * factor + self.pcsa * passive_stress_factor(l_r, self.params)
        if self.short_range_stiffness:
            force += self.short_range_terms(activation, length)[0]
        return force, active * slope / self.max_velocity

    def damping(self, activation, length, velocity):
        """Return dF_CE/d(velocity) [N s/m] (>= 0) for the current state (implicit damping)."""
        l_r = length / self.optimum_length
        v_r = velocity / self.max_velocity
        return (activation * self.max_active_force * force_length(l_r, self.params)
                * force_velocity_slope(v_r, self.params) / self.max_velocity)

    def isometric_neutral_force(self):
        """Return sigma_max * PCSA * f_L(l_0 / l_opt) [N]: F_CE per unit activation in neutral."""
        return self.max_active_force * force_length(1.0 / self.params.optimum_length_ratio,
                                                    self.params)


def first_order_activation(activation, excitation, dt, tau_act=0.01, tau_deact=0.04):
    """
    Advance activation one step of `dt` [s] towards `excitation` (optional dynamics).

    A first-order lag with activation and deactivation time constants [s]; the exact
    exponential update keeps activations in [0, 1] for any dt. Off by default in the
    simulation; the default constants (10 ms, 40 ms) are the activation and deactivation time
    constants of the Millard 2012 muscle in OpenSim (Millard et al. 2013, J Biomech Eng
    135:021005), the muscle model HYOID uses.
    """
    activation = np.asarray(activation, dtype=float)
    excitation = np.asarray(excitation, dtype=float)
    tau = np.where(excitation > activation, tau_act, tau_deact)
    return excitation + (activation - excitation) * np.exp(-dt / tau)
