"""
Static stability of the neck held in the neutral posture: whether it buckles.

The generalized stiffness K = -dQ/dq (48 x 48) of the passive spine, gravity, the muscle
segments at fixed activation (tension along the current path, so the geometric stiffness of
the paths is included) and the fixture's reaction (its geometric stiffness: the reaction
turns with the skull, see held_force) is taken by central differences at the neutral
posture. The fixture
removes the skull's motions: all six ('rigid': K restricted to the motions with J dq = 0, J
the skull's Jacobian at the head COG) or all but the vertical translation ('vertical_free').
A negative eigenvalue of the restricted stiffness is a buckling mode: the posture is not a
stable equilibrium and the spine deforms until ligaments or facets stop it.

A stable held neck still creeps towards its equilibrium as slowly as its softest modes
allow: `held_relaxation` solves K v = lambda C v on the held motions, with C the damping
at rest (the joints' damping plus J^T B J of the tendons, B the muscles' force-velocity
slope at the step's activations), at any posture; 1 / lambda are the relaxation times
[s]. A mode slower than an isometric step's hold does not settle within it.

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


def _translations(neck):
    """Return the mask (48,) of the neck DOFs that are translations (the rest rotate)."""
    return np.array([name.rsplit('_', 1)[1][0] == 't'
                     for name in neck.dof_names[neck.neck_dofs]])


def _held_jacobian(neck, qpos, fixture):
    """Return the rows of the skull's Jacobian at the head COG (x 48) the fixture holds."""
    if fixture not in FIXTURE_ROWS:
        raise ValueError(f'fixture {fixture!r}: expected one of {", ".join(FIXTURE_ROWS)}')
    data = mujoco.MjData(neck.model)
    data.qpos[:] = qpos
    mujoco.mj_forward(neck.model, data)
    jacp = np.zeros((3, neck.model.nv))
    jacr = np.zeros((3, neck.model.nv))
    mujoco.mj_jacSite(neck.model, data, jacp, jacr, neck.head_cog_site)
    return np.vstack([jacp, jacr])[FIXTURE_ROWS[fixture]][:, neck.neck_dofs]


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


def held_force(neck, data, qpos, activation):
    """
    Return generalized_force plus the fixture's reaction [N, N m] at rest at `qpos` (nv,).

    The weld is switched on in `data` and MuJoCo's constraint force computed with the
    project's forces applied. Along the motions the fixture allows, the reaction does no
    work to first order, but it turns with the skull: the derivative of this force there
    holds the reaction's geometric stiffness, which generalized_force alone misses (for the
    relaxed neck held under gravity it raised the slowest mode's stiffness by 35 %, and the
    simulated decay follows the stiffness with it).
    """
    force = generalized_force(neck, data, qpos, activation)
    data.qfrc_applied[:] = force + data.qfrc_bias
    data.eq_active[neck.fixture_id] = 1
    mujoco.mj_forward(neck.model, data)
    held = data.qfrc_applied - data.qfrc_bias + data.qfrc_constraint
    data.qfrc_applied[:] = 0.0
    return held


def neutral_stiffness(neck, activation, qpos=None, held=False):
    """
    Return the symmetric part of K = -dQ/dq [N/m, N, N m/rad] over the 48 neck DOFs.

    At the neutral posture, or at `qpos` (nq,) if given; held: with the fixture's reaction
    (held_force), for use on the motions the fixture allows.
    """
    data = mujoco.MjData(neck.model)
    base = neck.model.qpos0 if qpos is None else np.asarray(qpos, dtype=float)
    force = held_force if held else generalized_force
    neck_dofs = np.arange(neck.model.nv)[neck.neck_dofs]
    stiffness = np.zeros((neck_dofs.size, neck_dofs.size))
    for column, dof in enumerate(neck_dofs):
        step = np.zeros(neck.model.nq)
        step[dof] = STEP
        plus = force(neck, data, base + step, activation)
        minus = force(neck, data, base - step, activation)
        stiffness[:, column] = -(plus - minus)[neck_dofs] / (2.0 * STEP)
    return 0.5 * (stiffness + stiffness.T)


def damping_at_rest(neck, activation, qpos):
    """
    Return the damping C = -dQ/dqdot [N s/m, N m s/rad] over the 48 neck DOFs at rest.

    The joints' damping plus J^T B J, B the tendons' damping: their own, and the muscles'
    force-velocity slope at zero velocity under `activation` (258,).
    """
    data = mujoco.MjData(neck.model)
    data.qpos[:] = qpos
    mujoco.mj_forward(neck.model, data)
    jacobian = neck.tendon_jacobian(data.ten_J)[:, neck.neck_dofs]
    tendon = neck.base_tendon_damping.copy()
    muscles = neck.muscle_slice
    tendon[muscles] += neck.muscles.damping(activation, data.ten_length[muscles],
                                            np.zeros(neck.n_muscles))
    joints = np.diag(neck.base_dof_damping[neck.neck_dofs])
    return joints + jacobian.T @ (tendon[:, None] * jacobian)


def _held_motions(neck, qpos, fixture, scale=1.0):
    """
    Return a basis (48 x k) of the neck motions the fixture allows at `qpos`.

    In the coordinates q / scale if `scale` (48,) is given.
    """
    constraint = _held_jacobian(neck, qpos, fixture) * scale
    _, singular, vt = np.linalg.svd(constraint)
    return vt[int((singular > 1e-9 * singular[0]).sum()):].T


def neutral_fixture_load(neck, activation, fixture='rigid'):
    """
    Return the load [N, N m] (6,) the head would put on the fixture if the neck stayed neutral.

    The dynamic model's own version of the static model's equations: the rotational rows of
    its generalized force at the neutral posture under `activation` (258,) (muscles,
    passive joints, gravity; the translations left out, as the static model's spherical
    joints do), balanced in the least-squares sense by a fixture wrench at the head COG in
    the directions `fixture` holds (the vertical force stays 0 for 'vertical_free'). Set
    against the request it separates the two sources of a static-vs-dynamic deviation:
    what the two models' equations disagree on at neutral (moment arms about the joint
    centres against the ICRs, the band's residuals, an atlas the 21-DOF model does not
    balance), and what the spine's deformation under the load adds at steady state.
    """
    qpos = neck.model.qpos0
    force = generalized_force(neck, mujoco.MjData(neck.model), qpos,
                              activation)[neck.neck_dofs]
    rotations = ~_translations(neck)
    jacobian = _held_jacobian(neck, qpos, fixture)[:, rotations]
    # Q + J^T w_skull = 0 on the rotational rows; the head's load on the fixture is -w_skull.
    reaction = np.linalg.lstsq(jacobian.T, -force[rotations], rcond=None)[0]
    load = np.zeros(6)
    load[FIXTURE_ROWS[fixture]] = -reaction
    return load


@dataclasses.dataclass
class RelaxationResult:
    """Relaxation of the held neck towards its equilibrium (see held_relaxation)."""

    times: np.ndarray  # [s] 1 / lambda of the stable modes, slowest first
    unstable_modes: int  # modes with lambda <= 0 (they do not relax: they buckle)
    slowest_dof: str  # the DOF with the largest share of the slowest stable mode


def held_relaxation(neck, activation, qpos, fixture='rigid'):
    """
    Return the RelaxationResult of the held neck at posture `qpos` (nq,) under `activation`.

    Solves K v = lambda C v on the motions the fixture allows (K: neutral_stiffness at qpos
    with the fixture's reaction, C: damping_at_rest); a stable mode's displacement decays as
    exp(-lambda t).
    """
    import scipy.linalg
    motions = _held_motions(neck, qpos, fixture)
    stiffness = motions.T @ neutral_stiffness(neck, activation, qpos, held=True) @ motions
    damping = motions.T @ damping_at_rest(neck, activation, qpos) @ motions
    rates, vectors = scipy.linalg.eigh(stiffness, damping)
    stable = rates > 0.0
    names = neck.dof_names[neck.neck_dofs]
    if not stable.any():
        return RelaxationResult(np.zeros(0), int(rates.size), '')
    slowest = motions @ vectors[:, np.flatnonzero(stable)[0]]
    return RelaxationResult(1.0 / rates[stable], int((~stable).sum()),
                            names[int(np.argmax(np.abs(slowest)))])


def held_stability(neck, activation, fixture='rigid'):
    """
    Return the StabilityResult of the neck at neutral with `activation` (258,) held fixed.

    fixture: 'rigid' (the skull fixed in all six directions) or 'vertical_free' (free to
    move vertically).
    """
    names = neck.dof_names[neck.neck_dofs]
    scale = np.where(_translations(neck), CHARACTERISTIC_LENGTH, 1.0)
    motions = _held_motions(neck, neck.model.qpos0, fixture, scale)
    stiffness = neutral_stiffness(neck, activation, held=True) * np.outer(scale, scale)
    eigenvalues, vectors = np.linalg.eigh(motions.T @ stiffness @ motions)
    softest = motions @ vectors[:, 0]
    return StabilityResult(int((eigenvalues < 0.0).sum()), eigenvalues,
                           names[int(np.argmax(np.abs(softest)))])
