"""
Static vs dynamic verification (de Bruijn et al. 2016, section 7), as plain numpy.

The static model's activations, held constant, are fed to the dynamic model with the skull
fixed at the head COG; once the joints have settled the load on the fixture is compared with
the load the static model delivers for the same activations.

Steady state: after the activations last changed, the head load has settled when, over the
last `window` seconds of simulated time (default 0.1 s), every force component stays within
`force_band` (0.5 % of |F| + 0.05 N) and every moment component within `moment_band`
(0.5 % of |M| + 0.005 N m) of the window mean. The paper simulated 1 s; a step that has not
settled after `max_wait` (1 s) is compared anyway and marked unsettled.
"""

import collections
import dataclasses

import numpy as np


@dataclasses.dataclass
class SettledLoad:
    """The outcome of one steady-state wait."""

    settled: bool
    time: float  # [s] simulated time of the decision
    settling_time: float  # [s] since the activations changed
    load: np.ndarray  # (6,) mean head load over the window [N, N m]


class SteadyStateDetector:
    """Decide when the isometric head load has settled after an activation change."""

    def __init__(self, window=0.1, max_wait=1.0, force_band=(0.005, 0.05),
                 moment_band=(0.005, 0.005)):
        """Bands are (relative, absolute [N or N m]); times in seconds of simulated time."""
        self.window, self.max_wait = window, max_wait
        self.force_band, self.moment_band = force_band, moment_band
        self.samples = collections.deque()
        self.start = None

    def restart(self, time):
        """Start waiting: the activations changed at `time` [s]."""
        self.start = time
        self.samples.clear()

    @property
    def waiting(self):
        """Return True while a wait is in progress."""
        return self.start is not None

    def add(self, time, load):
        """Add a head-load sample; return a SettledLoad when the wait ends, else None."""
        if self.start is None or time < self.start:
            return None
        self.samples.append((time, np.asarray(load, dtype=float)))
        while self.samples and self.samples[0][0] < time - self.window:
            self.samples.popleft()
        elapsed = time - self.start
        values = np.array([s[1] for s in self.samples])
        mean = values.mean(axis=0)
        if elapsed >= self.window and len(values) >= 3:
            force_tol = self.force_band[0] * np.linalg.norm(mean[:3]) + self.force_band[1]
            moment_tol = self.moment_band[0] * np.linalg.norm(mean[3:]) + self.moment_band[1]
            spread = np.abs(values - mean).max(axis=0)
            if spread[:3].max() <= force_tol and spread[3:].max() <= moment_tol:
                self.start = None
                return SettledLoad(True, time, elapsed, mean)
        if elapsed >= self.max_wait:
            self.start = None
            return SettledLoad(False, time, elapsed, mean)
        return None


def static_model_load(requested, feasible_scale):
    """
    Return the head load [N, N m] the static model delivers with the allocator's answer.

    The allocator's activations satisfy R^T F_CE + M_pas = N (s w) on every enforced row to
    its tolerance, for the requested load w and its feasible scale s (1 unless the load was
    beyond the model's strength), so the static model's load is s w. (Reconstructing a
    6-vector from the 21 joint moments by least squares is ill-posed: for a near-vertical
    spine a vertical head force and a sagittal moment give almost the same joint moments.)
    """
    return np.asarray(requested, dtype=float) * float(feasible_scale)


def compare(requested, static, measured):
    """
    Return the deviation figures of `measured` against `static` (6-vectors, N and N m).

    relative_deviation is along the requested direction d (unit 6-vector):
    |d . (measured - static)| / |d . static|; the force and moment parts are also compared
    as vectors.
    """
    requested, static, measured = (np.asarray(v, dtype=float) for v in
                                   (requested, static, measured))
    deviation = measured - static
    norm = np.linalg.norm(requested)
    direction = requested / norm if norm > 0 else np.zeros(6)
    along = direction @ static
    relative = abs(direction @ deviation) / abs(along) if abs(along) > 1e-9 else float('nan')
    force = np.linalg.norm(static[:3])
    moment = np.linalg.norm(static[3:])
    return {
        'deviation': deviation,
        'relative_deviation': relative,
        'relative_force_deviation': (np.linalg.norm(deviation[:3]) / force
                                     if force > 1e-9 else float('nan')),
        'relative_moment_deviation': (np.linalg.norm(deviation[3:]) / moment
                                      if moment > 1e-9 else float('nan')),
    }
