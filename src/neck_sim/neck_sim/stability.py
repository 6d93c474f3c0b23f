"""
Static stability of the neck held in the neutral posture: whether it buckles.

The generalized stiffness K = -dQ/dq (48 x 48) of the passive spine, gravity and the muscle
segments at fixed activation (tension along the current path, so the geometric stiffness of
the paths is included) is taken by central differences at the neutral posture. The fixture
removes the skull's motions: all six ('rigid': K restricted to the motions with J dq = 0, J
the skull's Jacobian at the head COG) or all but the vertical translation ('vertical_free').
A negative eigenvalue of the restricted stiffness is a buckling mode: the posture is not a
stable equilibrium and the spine deforms until ligaments or facets stop it.

Translations are measured in units of CHARACTERISTIC_LENGTH so that the eigenvalues of mixed
modes are comparable (N m per rad^2, a translation of 10 mm counting as 1 rad); the number
of negative eigenvalues does not depend on that choice (Sylvester's law of inertia).

Plain numpy + mujoco, no ROS.
"""

import dataclasses

import mujoco
import numpy as np

CHARACTERISTIC_LENGTH = 0.01  # [m] translation that counts as one radian in the eigenvalues
STEP = 1e-6  # [m or rad] central-difference step of the stiffness
FIXTURE_ROWS = {'rigid': [0, 1, 2, 3, 4, 5], 'vertical_free': [0, 1, 3, 4, 5]}


@dataclasses.dataclass
class StabilityResult:
    """Eigen-analysis of the held neck's stiffness at neutral."""

    unstable_modes: int  # number of negative eigenvalues
    eigenvalues: np.ndarray  # ascending [N m / rad^2, translations per CHARACTERISTIC_LENGTH]
    softest_dof: str  # the DOF with the largest share of the softest mode


def generalized_force(neck, data, qpos, activation):
    """Return the generalized force [N, N m] on every DOF at rest at `qpos` (nv,)."""
    data.qpos[:] = qpos
    data.qvel[:] = 0.0
    mujoco.mj_forward(neck.model, data)
    tension, _ = neck.tendon_tensions(activation, data.ten_length,
                                      np.zeros(neck.model.ntendon))
    force = -neck.tendon_transpose_product(data.ten_J, tension)
    force[neck.neck_dofs] += neck.intervertebral.generalized_force(data.qpos[neck.neck_dofs])
    return force - data.qfrc_bias


def neutral_stiffness(neck, activation):
    """Return the symmetric part of K = -dQ/dq [N/m, N, N m/rad] over the 48 neck DOFs."""
    data = mujoco.MjData(neck.model)
    neck_dofs = np.arange(neck.model.nv)[neck.neck_dofs]
    stiffness = np.zeros((neck_dofs.size, neck_dofs.size))
    for column, dof in enumerate(neck_dofs):
        step = np.zeros(neck.model.nq)
        step[dof] = STEP
        plus = generalized_force(neck, data, neck.model.qpos0 + step, activation)
        minus = generalized_force(neck, data, neck.model.qpos0 - step, activation)
        stiffness[:, column] = -(plus - minus)[neck_dofs] / (2.0 * STEP)
    return 0.5 * (stiffness + stiffness.T)


def held_stability(neck, activation, fixture='rigid'):
    """
    Return the StabilityResult of the neck at neutral with `activation` (258,) held fixed.

    fixture: 'rigid' (the skull fixed in all six directions) or 'vertical_free' (free to
    move vertically).
    """
    if fixture not in FIXTURE_ROWS:
        raise ValueError(f'fixture {fixture!r}: expected one of {", ".join(FIXTURE_ROWS)}')
    data = mujoco.MjData(neck.model)
    mujoco.mj_forward(neck.model, data)
    jacp = np.zeros((3, neck.model.nv))
    jacr = np.zeros((3, neck.model.nv))
    mujoco.mj_jacSite(neck.model, data, jacp, jacr, neck.head_cog_site)
    names = neck.dof_names[neck.neck_dofs]
    scale = np.array([CHARACTERISTIC_LENGTH if name.rsplit('_', 1)[1][0] == 't' else 1.0
                      for name in names])
    constraint = np.vstack([jacp, jacr])[FIXTURE_ROWS[fixture]][:, neck.neck_dofs] * scale
    _, singular, vt = np.linalg.svd(constraint)
    motions = vt[int((singular > 1e-9 * singular[0]).sum()):].T  # basis of allowed motions
    stiffness = neutral_stiffness(neck, activation) * np.outer(scale, scale)
    eigenvalues, vectors = np.linalg.eigh(motions.T @ stiffness @ motions)
    softest = motions @ vectors[:, 0]
    return StabilityResult(int((eigenvalues < 0.0).sum()), eigenvalues,
                           names[int(np.argmax(np.abs(softest)))])
