"""
The dynamic neck: MuJoCo skeleton plus Hill muscles, ligaments, facets and discs.

Plain Python (numpy, mujoco), no ROS. Each step: MuJoCo computes positions, velocities and
the tendon lengths, velocities and Jacobians (mj_step1); the passive spine and the 258
muscles give tendon tensions T and joint forces Q_iv, all vectorized; the generalized force
-J^T T + Q_iv goes into qfrc_applied; the step is finished implicitly in the stiff passive
laws and the muscles' force-velocity damping: MuJoCo's implicitfast update with the damping
matrix built densely here (NeckSimulation._dense_implicit_step), or MuJoCo's own mj_step2
with the damping written into the model (ModelOptions.implicit_solve='mujoco', the
reference). With RK4 (the original's integrator, used as the speed and accuracy reference)
the forces are held over the step.
"""

import dataclasses

import mujoco
from neck_sim.checks import InputError
from neck_sim.hill import MuscleSet
from neck_sim.model_builder import build_mjcf, DATA_DIR, NeckModelData
from neck_sim.model_tables import ModelTables
from neck_sim.passive import (facet_compression, facet_compression_and_stiffness,
                              facet_stiffness, IntervertebralLaws, ligament_stiffness,
                              ligament_tension, ligament_tension_and_stiffness)
import numpy as np

BAD_ACCELERATION = int(mujoco.mjtWarning.mjWARN_BADQACC)
IMPLICIT_SOLVES = ('dense', 'mujoco')
# Pivots of the implicit step's Cholesky factorization at or below this mean a matrix that
# is not positive definite (mju_cholFactor then counts a lower rank).
_MIN_PIVOT = 1e-15


class SimulationError(RuntimeError):
    """The state went non-finite or MuJoCo flagged a numerical failure."""

    def __init__(self, message, time=None, dof=None):
        """Store the simulated time [s] and the offending DOF name with the message."""
        super().__init__(message)
        self.time = time
        self.dof = dof


@dataclasses.dataclass
class ModelOptions:
    """How to build the MuJoCo model."""

    timestep: float = 1e-3  # [s] see benchmarks/sim_speed.py
    integrator: str = 'implicitfast'
    include_meshes: bool = False
    # Integrate the stiff passive laws and the muscles' force-velocity damping implicitly
    # (implicit and implicitfast integrators only; see NeckSimulation._apply_forces).
    implicit_stiffness: bool = True
    # With implicitfast and implicit_stiffness, who solves the implicit velocity update:
    # 'dense' (the project: one dense 48 x 48 solve with the damping matrix J^T B J built by
    # one matrix product) or 'mujoco' (the per-step damping written into the model for
    # MuJoCo's implicitfast, which adds J^T B J tendon by tendon; the same step to rounding,
    # about 250 us slower: the reference of the tests and of benchmarks/sim_speed.py).
    implicit_solve: str = 'dense'
    # q of the muscles' short-range stiffness about their neutral length (a study: 0, de
    # Bruijn's Hill law, is the model; see hill.MuscleSet).
    short_range_stiffness: float = 0.0
    # 'rigid': the skull welded to the world; 'vertical_free': welded to a carriage that
    # slides freely along z (see model_builder.build_mjcf).
    fixture: str = 'rigid'
    data_dir: str = str(DATA_DIR)


def tendon_band_groups(rownnz, rowadr, colind, nv, call_cost=20000):
    """
    Order the tendons by the DOF band their Jacobian rows span and group them.

    Returns (order, groups): tendon indices sorted by band, and (first row, last row + 1,
    first DOF, last DOF + 1) per group of consecutive rows, so that J^T diag(b) J is the sum
    of the groups' dense products over their bands only. Groups minimize the multiply-adds
    plus `call_cost` per group (one BLAS call). In this model every row starts at DOF 0 and
    ends at a joint's last DOF: eight bands, merged into a few groups.
    """
    low = np.array([colind[a:a + n].min() if n else 0 for a, n in zip(rowadr, rownnz)])
    high = np.array([colind[a:a + n].max() + 1 if n else 0 for a, n in zip(rowadr, rownnz)])
    order = np.lexsort((low, high))
    low, high = low[order], high[order]
    cuts = [0] + [k for k in range(1, len(order)) if high[k] != high[k - 1]] + [len(order)]

    def cost(a, b):  # rows cuts[a] .. cuts[b] in one group
        width = high[cuts[b] - 1] - low[cuts[a]:cuts[b]].min()
        return (cuts[b] - cuts[a]) * width * (width + 1) / 2 + call_cost

    best = [0.0] + [np.inf] * (len(cuts) - 1)
    start = [0] * len(cuts)
    for b in range(1, len(cuts)):
        for a in range(b):
            total = best[a] + cost(a, b)
            if total < best[b]:
                best[b], start[b] = total, a
    groups, b = [], len(cuts) - 1
    while b > 0:
        a = start[b]
        rows = slice(cuts[a], cuts[b])
        groups.append((cuts[a], cuts[b], int(low[rows].min()), int(high[cuts[b] - 1])))
        b = a
    return order, groups[::-1]


class NeckModel:
    """The compiled model and the per-element constants of its force laws."""

    def __init__(self, options=None):
        """Build the MJCF from the tables, compile it and read the neutral lengths."""
        self.options = options or ModelOptions()
        if self.options.implicit_solve not in IMPLICIT_SOLVES:
            raise ValueError(f'implicit_solve must be one of {IMPLICIT_SOLVES}, got '
                             f'{self.options.implicit_solve!r}')
        self.data = NeckModelData(self.options.data_dir)
        origins = {body: entry['origin'] for body, entry in self.data.bodies.items()}
        self.tables = ModelTables(self.options.data_dir, origins)
        self.xml = build_mjcf(self.data, self.tables, timestep=self.options.timestep,
                              integrator=self.options.integrator,
                              include_meshes=self.options.include_meshes,
                              fixture=self.options.fixture)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.muscle_names = self.tables.muscle_names
        self.n_muscles = len(self.tables.muscles)
        self.n_ligaments = len(self.tables.ligaments)
        self.n_facets = len(self.tables.facets)
        scratch = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, scratch)
        rest = scratch.ten_length.copy()
        self.muscle_slice = slice(0, self.n_muscles)
        self.ligament_slice = slice(self.n_muscles, self.n_muscles + self.n_ligaments)
        self.facet_slice = slice(self.n_muscles + self.n_ligaments, self.model.ntendon)
        self.neutral_length = rest
        # MuJoCo stores the tendon Jacobian sparse, with a fixed pattern in the model.
        self._jac_row = np.repeat(np.arange(self.model.ntendon), self.model.ten_J_rownnz)
        self._jac_col = self.model.ten_J_colind.copy()
        order = np.concatenate([np.arange(a, a + n) for a, n in
                                zip(self.model.ten_J_rowadr, self.model.ten_J_rownnz)])
        if not np.array_equal(order, np.arange(order.size)):
            raise RuntimeError('unexpected tendon Jacobian layout')
        self._jac_rownnz = self.model.ten_J_rownnz.copy()
        self._jac_rowadr = self.model.ten_J_rowadr.copy()
        self.band_order, self.band_groups = tendon_band_groups(
            self._jac_rownnz, self._jac_rowadr, self._jac_col, self.model.nv)
        self._band_rownnz = self._jac_rownnz[self.band_order]
        self._band_rowadr = self._jac_rowadr[self.band_order]
        self.muscles = MuscleSet([m.pcsa for m in self.tables.muscles], rest[self.muscle_slice],
                                 short_range_stiffness=self.options.short_range_stiffness)
        self.muscle_mass = np.array([m.mass for m in self.tables.muscles])
        self.muscle_groups = [m.muscle for m in self.tables.muscles]
        ligaments = self.tables.ligaments
        self.ligament_toe_rigidity = np.array([lig.toe_rigidity for lig in ligaments])
        self.ligament_rigidity = np.array([lig.rigidity for lig in ligaments])
        self.ligament_transition = np.array([lig.transition_strain for lig in ligaments])
        self.ligament_slack = np.array([lig.slack_strain for lig in ligaments])
        self.facet_gap = np.array([f.gap for f in self.tables.facets])
        self.intervertebral = IntervertebralLaws()
        self.neck_dofs = slice(0, 48)
        self.base_dof_damping = self.model.dof_damping.copy()
        self.base_tendon_damping = self.model.tendon_damping.copy()
        self.dof_names = [mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_JOINT,
                                            self.model.dof_jntid[i])
                          for i in range(self.model.nv)]
        self.skull_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, 'skull')
        self.head_cog_site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, 'head_cog')
        self.fixture_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_EQUALITY,
                                            'head_fixture')

    def tendon_transpose_product(self, ten_j, tension):
        """Return J^T tension (nv,) for MuJoCo's sparse tendon Jacobian values `ten_j`."""
        return np.bincount(self._jac_col, weights=ten_j * tension[self._jac_row],
                           minlength=self.model.nv)

    def tendon_jacobian(self, ten_j):
        """Return the dense tendon Jacobian (ntendon x nv) [m/rad or m/m]."""
        dense = np.zeros((self.model.ntendon, self.model.nv))
        dense[self._jac_row, self._jac_col] = ten_j
        return dense

    def fill_tendon_jacobian(self, ten_j, dense, band_order=False):
        """
        Write MuJoCo's sparse tendon Jacobian values `ten_j` into `dense` (ntendon x nv).

        band_order: rows in the order of self.band_order instead of MuJoCo's.
        """
        if band_order:
            rownnz, rowadr = self._band_rownnz, self._band_rowadr
        else:
            rownnz, rowadr = self._jac_rownnz, self._jac_rowadr
        mujoco.mju_sparse2dense(dense, ten_j, rownnz, rowadr, self._jac_col)

    def tendon_laws(self, activation, length, velocity):
        """
        Return the tendon tensions [N], the muscle forces [N] and the tensions' slopes.

        The slopes: d(tension)/d(length) [N/m] of the ligaments and facets (the muscles'
        short-range stiffness, 0 without it) and d(tension)/d(velocity) [N s/m] of the
        muscles (0 for the others). One evaluation of each law (the simulation's hot path);
        equal to tendon_tensions, tendon_stiffness and MuscleSet.damping to rounding.
        """
        muscle, lig, fac = self.muscle_slice, self.ligament_slice, self.facet_slice
        tension = np.empty(self.model.ntendon)
        stiffness = np.zeros(self.model.ntendon)
        damping = np.zeros(self.model.ntendon)
        tension[muscle], damping[muscle] = self.muscles.force_and_damping(
            activation, length[muscle], velocity[muscle])
        tension[lig], stiffness[lig] = ligament_tension_and_stiffness(
            length[lig], self.neutral_length[lig], self.ligament_toe_rigidity,
            self.ligament_rigidity, self.ligament_transition, self.ligament_slack)
        push, stiffness[fac] = facet_compression_and_stiffness(
            length[fac], self.neutral_length[fac], self.facet_gap)
        tension[fac] = -push
        if self.muscles.short_range_stiffness:
            stiffness[muscle] = self.muscles.short_range_terms(activation, length[muscle])[1]
        return tension, tension[muscle].copy(), stiffness, damping

    def tendon_stiffness(self, length):
        """Return d(tension)/d(length) [N/m] (>= 0) of the ligaments and facets (0: muscles)."""
        stiffness = np.zeros(self.model.ntendon)
        lig, fac = self.ligament_slice, self.facet_slice
        stiffness[lig] = ligament_stiffness(length[lig], self.neutral_length[lig],
                                            self.ligament_toe_rigidity, self.ligament_rigidity,
                                            self.ligament_transition, self.ligament_slack)
        stiffness[fac] = facet_stiffness(length[fac], self.neutral_length[fac], self.facet_gap)
        return stiffness

    def tendon_tensions(self, activation, length, velocity):
        """Return all tendon tensions [N] (facets negative: they push) and the muscle forces."""
        muscle_force = self.muscles.forces(activation, length[self.muscle_slice],
                                           velocity[self.muscle_slice])[0]
        lig = self.ligament_slice
        ligament = ligament_tension(length[lig], self.neutral_length[lig],
                                    self.ligament_toe_rigidity, self.ligament_rigidity,
                                    self.ligament_transition, self.ligament_slack)
        fac = self.facet_slice
        facet = facet_compression(length[fac], self.neutral_length[fac], self.facet_gap)
        return np.concatenate([muscle_force, ligament, -facet]), muscle_force


class NeckSimulation:
    """One simulated neck: state, activations in, state and loads out."""

    def __init__(self, neck_model=None, options=None):
        """Use `neck_model` (or build one from `options`) and start in the neutral posture."""
        self.neck = neck_model or NeckModel(options)
        self.model = self.neck.model
        self.data = mujoco.MjData(self.model)
        self.activation = np.zeros(self.neck.n_muscles)
        self.muscle_force = np.zeros(self.neck.n_muscles)
        self.external_moment = np.zeros(3)  # [N m] pure moment on the skull, world frame
        # False: the muscles carry no force at all (the ligamentous spine of in vitro tests).
        self.muscles_enabled = True
        self._rk4 = self.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
        # The implicit treatment needs an integrator that is implicit in tendon and joint
        # damping (implicit, implicitfast); RK4 and Euler run the laws explicitly.
        self._implicit_passive = self.neck.options.implicit_stiffness and (
            self.model.opt.integrator in (mujoco.mjtIntegrator.mjINT_IMPLICIT,
                                          mujoco.mjtIntegrator.mjINT_IMPLICITFAST))
        # The project's dense implicit solve (ModelOptions.implicit_solve) replaces MuJoCo's
        # integrator step: MuJoCo then sees the compiled DOF damping and no tendon damping.
        self._dense_implicit = (
            self._implicit_passive and self.neck.options.implicit_solve == 'dense'
            and self.model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
        self.model.dof_damping[:] = self.neck.base_dof_damping
        self.model.tendon_damping[:] = (0.0 if self._dense_implicit
                                        else self.neck.base_tendon_damping)
        nv = self.model.nv
        self._jacobian = np.zeros((self.model.ntendon, nv))
        self._mass_matrix = np.zeros((nv, nv))
        self._diagonal = np.arange(nv)
        self._acceleration = np.zeros(nv)
        self.reset()

    @property
    def time(self):
        """Return the simulated time [s]."""
        return float(self.data.time)

    def reset(self):
        """Return to the neutral posture at rest, time 0 (activations are kept)."""
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)

    def set_activation(self, activation):
        """
        Set the 258 muscle activations [0..1] held from now on.

        Raises InputError (state untouched) for a wrong length, non-finite values or values
        outside [0, 1].
        """
        values = np.asarray(activation, dtype=float)
        if values.shape != self.activation.shape:
            raise InputError(f'activation vector has shape {values.shape}, expected '
                             f'({self.neck.n_muscles},)')
        if not np.all(np.isfinite(values)):
            raise InputError(f'activation has non-finite entries at '
                             f'{np.flatnonzero(~np.isfinite(values))[:5].tolist()}')
        if values.min() < 0.0 or values.max() > 1.0:
            raise InputError('activations must lie in [0, 1]')
        self.activation = values.copy()

    def set_fixture(self, fixed):
        """
        Weld the skull to the fixture in its neutral pose (isometric mode) or free it.

        The weld's reference is the neutral (qpos0) pose, as in the paper's isometric
        protocol, which starts from neutral; switch it on after reset().
        """
        self.data.eq_active[self.neck.fixture_id] = 1 if fixed else 0

    def _apply_forces(self):
        d = self.data
        tension, self.muscle_force = self.neck.tendon_tensions(
            self.activation, d.ten_length, d.ten_velocity)
        if not self.muscles_enabled:
            tension[self.neck.muscle_slice] = 0.0
            self.muscle_force[:] = 0.0
        d.xfrc_applied[self.neck.skull_id, 3:] = self.external_moment
        if self._implicit_passive:
            # Implicit Euler for the stiff passive laws: with the damping D = C + dt K (K the
            # local stiffness), MuJoCo's implicit velocity update solves
            # (M + dt C + dt^2 K) v' = M v + dt (f - (C + dt K) v), the backward-Euler step of
            # f(q + dt v'). Velocity terms vanish at rest, so equilibria are unchanged.
            dt = self.model.opt.timestep
            m = self.model
            neck = self.neck.neck_dofs
            m.dof_damping[neck] = (self.neck.base_dof_damping[neck]
                                   + dt * self.neck.intervertebral.stiffness(d.qpos[neck]))
            # The muscles' force-velocity dependence is a damping b = dT/dv: MuJoCo treats it
            # implicitly as tendon damping, which adds the tension b v itself, so b v is
            # taken out of the applied tension to count it once.
            muscle = self.neck.muscle_slice
            damping = self.neck.base_tendon_damping + dt * self.neck.tendon_stiffness(
                d.ten_length)
            if self.muscles_enabled:
                damping[muscle] += self.neck.muscles.damping(
                    self.activation, d.ten_length[muscle], d.ten_velocity[muscle])
                damping[muscle] += dt * self.neck.muscles.short_range_terms(
                    self.activation, d.ten_length[muscle])[1]
            m.tendon_damping[:] = damping
            tension[muscle] -= damping[muscle] * d.ten_velocity[muscle]
            # mj_step1 computed the damping forces with the old coefficients: redo them.
            mujoco.mj_passive(m, d)
        d.qfrc_applied[:] = -self.neck.tendon_transpose_product(d.ten_J, tension)
        d.qfrc_applied[self.neck.neck_dofs] += self.neck.intervertebral.generalized_force(
            d.qpos[self.neck.neck_dofs])

    def _dense_implicit_step(self):
        """
        Finish the step that mj_step1 began: forces, constraint, implicit update, advance.

        The same step as MuJoCo's implicitfast with the damping of _apply_forces written into
        the model (to rounding: a test compares them), cheaper: MuJoCo adds the tendon
        damping's J^T B J tendon by tendon (333 tendons of up to 48 DOFs), here it is one
        product of the dense Jacobian. The damping forces are applied explicitly and the
        velocity update solves (M + dt D) qacc = qfrc_smooth + qfrc_constraint with
        D = diag(DOF damping) + J^T diag(tendon damping) J, as mj_implicit does.
        """
        m, d, neck = self.model, self.data, self.neck
        dt = m.opt.timestep
        jacobian = self._jacobian
        order = neck.band_order  # the Jacobian's rows in band order (see the product below)
        neck.fill_tendon_jacobian(d.ten_J, jacobian, band_order=True)
        tension, self.muscle_force, stiffness, muscle_damping = neck.tendon_laws(
            self.activation, d.ten_length, d.ten_velocity)
        muscle = neck.muscle_slice
        if not self.muscles_enabled:
            tension[muscle] = 0.0
            self.muscle_force = np.zeros(neck.n_muscles)
            muscle_damping[:] = 0.0
            stiffness[muscle] = 0.0
        # Ligaments and facets: backward Euler, their force includes -(C + dt K) v (see
        # _apply_forces). Muscles: the linearized force-velocity step, their tension T(v)
        # already holds the b v that the implicit damping b accounts for.
        damping = neck.base_tendon_damping + dt * stiffness
        total = tension + damping * d.ten_velocity
        total[muscle] = tension[muscle]
        damping += muscle_damping
        applied = -(jacobian.T @ total[order])
        dofs = neck.neck_dofs
        force, joint_stiffness = neck.intervertebral.force_and_stiffness(d.qpos[dofs])
        applied[dofs] += force - dt * joint_stiffness * d.qvel[dofs]
        dof_damping = neck.base_dof_damping.copy()
        dof_damping[dofs] += dt * joint_stiffness
        d.qfrc_applied[:] = applied
        d.xfrc_applied[neck.skull_id, 3:] = self.external_moment
        # mj_step2 up to its integrator.
        mujoco.mj_fwdActuation(m, d)
        mujoco.mj_fwdAcceleration(m, d)
        mujoco.mj_fwdConstraint(m, d)
        mujoco.mj_sensorAcc(m, d)
        mujoco.mj_checkAcc(m, d)
        # mj_implicit (implicitfast) with D built here; damping >= 0 so D = W^T W + diag.
        mujoco.mj_fullM(m, d, self._mass_matrix)
        # The Jacobian is rebuilt next step: scale it in place (one 333 x 48 buffer in cache).
        jacobian *= np.sqrt(dt * damping[order])[:, None]
        matrix = self._mass_matrix
        for first, end, low, high in neck.band_groups:  # each group's rows span its band only
            rows = jacobian[first:end, low:high]
            matrix[low:high, low:high] += rows.T @ rows
        matrix[self._diagonal, self._diagonal] += dt * dof_damping
        if mujoco.mju_cholFactor(matrix, _MIN_PIVOT) != len(matrix):
            raise SimulationError(f'implicit step matrix not positive definite at t = '
                                  f'{d.time:.6f} s', time=float(d.time))
        qacc = self._acceleration
        mujoco.mju_cholSolve(qacc, matrix, d.qfrc_smooth + d.qfrc_constraint)
        d.qvel += dt * qacc
        mujoco.mj_integratePos(m, d.qpos, d.qvel, dt)
        d.time += dt
        d.qacc_warmstart[:] = d.qacc

    def step(self, count=1):
        """Advance `count` steps; raise SimulationError if the state goes non-finite."""
        m, d = self.model, self.data
        for _ in range(count):
            mujoco.mj_step1(m, d)
            if self._dense_implicit:
                self._dense_implicit_step()
            else:
                self._apply_forces()
                if self._rk4:
                    mujoco.mj_step(m, d)
                else:
                    mujoco.mj_step2(m, d)
            if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
                self._raise_non_finite()
            if d.warning[BAD_ACCELERATION].number:
                # MuJoCo has already reset the state; report where it went wrong.
                dof = self.neck.dof_names[int(d.warning[BAD_ACCELERATION].lastinfo)]
                raise SimulationError(f'acceleration went non-finite at t = {d.time:.6f} s, '
                                      f'first at DOF {dof} (MuJoCo reset the state)',
                                      time=float(d.time), dof=dof)

    def _raise_non_finite(self):
        d = self.data
        bad = np.flatnonzero(~(np.isfinite(d.qpos) & np.isfinite(d.qvel)))
        dof = self.neck.dof_names[int(bad[0])]
        raise SimulationError(f'state went non-finite at t = {d.time:.6f} s, first at DOF '
                              f'{dof}', time=float(d.time), dof=dof)

    def run(self, duration):
        """Advance by `duration` seconds [s] of simulated time."""
        self.step(int(round(duration / self.model.opt.timestep)))

    def joint_rotations(self):
        """Return the 8 x 3 rotations [rad] (rx, ry, rz) of the intervertebral joints."""
        return self.data.qpos[self.neck.neck_dofs].reshape(8, 6)[:, 3:].copy()

    def fixture_wrench(self):
        """
        Return the load the head exerts on the fixture (force [N], moment [N m]) at the COG.

        World frame (= T1 frame). Valid in isometric mode. The weld's generalized force on the
        neck DOFs equals J^T w for the wrench w it applies to the skull at the COG (J: the
        skull's 6 x 48 Jacobian there), so w is recovered by least squares, independent of
        MuJoCo's internal weld parametrization.
        """
        m, d = self.model, self.data
        if not d.eq_active[self.neck.fixture_id]:
            return np.zeros(3), np.zeros(3)
        jacp = np.zeros((3, m.nv))
        jacr = np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jacp, jacr, self.neck.head_cog_site)
        neck = self.neck.neck_dofs
        wrench = np.linalg.lstsq(np.vstack([jacp, jacr])[:, neck].T, d.qfrc_constraint[neck],
                                 rcond=None)[0]
        return -wrench[:3], -wrench[3:]
