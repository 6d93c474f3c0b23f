"""
The 258-muscle load-sharing problem and the maximum isometric strength (MVC).

Plain numpy + proxsuite (+ scipy's HiGHS for the linear programs), no ROS.

Load sharing (de Bruijn et al. 2016, section 5): with activations x (0 <= x <= cap <= 1),
F_CE = x * F_max (F_max = sigma_max PCSA f_L(l_0 / l_opt), isometric, neutral length),

    minimize  J(x) = sum_k m_k (c1 sigma_k + c2 (sigma_k / sigma_max)^2),  sigma_k = F_k / PCSA_k
    subject to |(R^T F_CE + M_pas - M_des)_i| <= tol * |M_des|  for every enforced row i,

with M_des = N [F_head; M_head]. The metabolic cost of Praagman et al. 2006 (J Biomech 39:758)
is cross-bridge cycling (linear in stress) plus calcium re-uptake (nonlinear), weighted by
segment mass; its parts are 1:2 at maximal activation, so c1 sigma_max : c2 = 1 : 2. The
constants are c1 = 1 / (2 sigma_max) [1/Pa] and c2 = 1 [-], which makes J dimensionless per
kg: J [kg] = sum_k m_k (sigma_k / (2 sigma_max) + (sigma_k / sigma_max)^2). Only the ratio
matters for the pattern; MVC does not depend on the cost at all. The tolerance's floor
(0.01 N m) keeps the band open for a zero requested load.

Variants: 'full' (all 21 rows of Eq. 9) and 't1c7' (only the three T1-C7 rows, as Oi 2004
and Vasavada 1998). Per-group activation caps (e.g. scapular muscles at 0.3 or 0).

The QP is set up once (Hessian, constraint matrix, bounds) and each new load only changes the
constraint bounds, warm-started from the previous solution or from that of the most similar
load solved before (SolutionMemory; MuscleAllocator.warm_up fills it). The fast path
(BandedSeparableQP, a semismooth Newton method on the 21-variable dual) exploits the diagonal
Hessian, its iteration compiled with numba (newton_kernel; without numba the numpy
reference, solve_reference, runs the same steps); the active-set solver daqp solves whatever
the fast path does not certify, then proxsuite, then clarabel (through qpsolvers) the rare
case neither can; proxsuite is the reference in the tests and benchmarks.
"""

import dataclasses
import threading
import time
import warnings

import daqp
import numpy as np
import proxsuite
import qpsolvers
from scipy import sparse
from scipy.linalg import cho_factor
from scipy.linalg.lapack import dgesv as _general_solve, dpotrs as _cholesky_solve
from scipy.optimize import linprog

from neck_muscle_allocator import newton_kernel  # noqa: I100
from neck_muscle_allocator.static_model import SCAPULAR_GROUPS
from neck_sim import interface

VARIANTS = {'full': None, 't1c7': slice(0, 3)}
STATUS_OK = 'ok'
STATUS_INFEASIBLE = 'infeasible'
STATUS_INVALID = 'invalid_input'
STATUS_SOLVER_ERROR = 'solver_error'
TOLERANCE_FLOOR = 0.01  # [N m]
# Solver accuracy [N m on the equilibrium rows, scaled cost units on the optimality
# conditions]; a row counts as met if inside its band widened by this much.
SOLVER_TOLERANCE = 1e-6
MVC_FRACTION = 0.999  # activations 'at MVC' are solved at this fraction of the limit
# A load within this fraction above its strength limit counts as 'at the limit' (answered at
# MVC_FRACTION of the limit, status OK): there the feasible set is nearly a point, and the
# generic solvers took 0.5-1.2 s to settle it.
LIMIT_MARGIN = 1e-3
SOLVERS = ('dual_newton', 'proxqp')
# Time limits [s] of the generic solvers: an answer (or a reported failure) always comes.
INTERIOR_POINT_TIME_LIMIT = 1.0
LP_TIME_LIMIT = 1.0
# Shares of the unconstrained metric tried in turn by BandedSeparableQP when a Newton step's
# line search stalls (see solve); 0.1 lets it leave points where no muscle is free.
REGULARIZATION = (1e-9, 1e-3, 0.1)
_REGULARIZATION = np.array(REGULARIZATION)
# Step lengths of the fast path's backtracking line search: 1, 1/2, ... while above 1e-3.
LINE_SEARCH_STEPS = 0.5 ** np.arange(10)
# Load fractions of the fast path's last attempt, from zero multipliers (see _solve_fast).
CONTINUATION = (0.5, 1.0)
# The fast path's memory of solved loads (SolutionMemory): entries kept, and how many of the
# nearest are tried as starts. Random loads within strength (the atlas model, 1200 loads of
# three seeds): p99 5.6-7.6 ms without it, 2.5-3.3 ms with it (benchmarks/allocator_speed.py).
MEMORY_CAPACITY = 2000
# Exact strength limits remembered by load direction (StrengthEnvelope), and how close two
# unit directions must be (1 - cosine) to share one: the same direction up to rounding.
ENVELOPE_CAPACITY = 2000
SAME_DIRECTION = 1e-12
# A load whose F at the last multipliers is within this many band half-widths counts as
# like the last one: it starts there without looking for another start.
NEAR_LAST = 2.0
# Loads the allocator node solves at start-up to fill the memory (about 0.6 s).
DEFAULT_WARM_UP_LOADS = 100
# daqp's iteration limit: about 30 us an iteration here, the hardest random loads took 370.
ACTIVE_SET_ITERATIONS = 2000
MEMORY_CANDIDATES = 3
PROXQP_GUESS = proxsuite.proxqp.InitialGuess.COLD_START_WITH_PREVIOUS_RESULT
MVC_DIRECTIONS = {
    # name: unit head load [F (N); M (N m)] the head applies to the environment, T1 frame.
    'flexion': (1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    'flexion_left': (np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0, 0.0, 0.0),
    'lateral_left': (0.0, 1.0, 0.0, 0.0, 0.0, 0.0),
    'extension_left': (-np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0, 0.0, 0.0),
    'extension': (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    'extension_right': (-np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0, 0.0, 0.0),
    'lateral_right': (0.0, -1.0, 0.0, 0.0, 0.0, 0.0),
    'flexion_right': (np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0, 0.0, 0.0),
    'axial_rotation_left': (0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
    'axial_rotation_right': (0.0, 0.0, 0.0, 0.0, 0.0, -1.0),
}


class AllocatorInputError(ValueError):
    """A requested load or setting is malformed (non-finite, wrong shape, unknown name)."""


@dataclasses.dataclass
class Allocation:
    """The answer to one load request (SI units)."""

    status: str
    activation: np.ndarray  # (258,) [-]
    force: np.ndarray  # (258,) [N] F_CE
    requested_load: np.ndarray  # (6,) [N, N m]
    feasible_scale: float  # 1 when feasible; else the largest feasible fraction of the load
    cost: float  # J [kg]
    residual: float  # max over enforced rows of |R^T F + M_pas - M_des| [N m]
    tolerance: float  # allowed |row residual| [N m]
    solve_time: float  # [s]
    message: str = ''


def load_vector(force, moment):
    """Return the checked 6-vector [F; M]; raise AllocatorInputError for bad input."""
    try:
        vector = np.concatenate([np.asarray(force, dtype=float).reshape(-1),
                                 np.asarray(moment, dtype=float).reshape(-1)])
    except (TypeError, ValueError) as error:
        raise AllocatorInputError(f'head load is not numeric: {error}') from None
    if vector.shape != (6,):
        raise AllocatorInputError(f'head load needs 3 force and 3 moment components, got '
                                  f'{vector.shape[0]}')
    if not np.all(np.isfinite(vector)):
        raise AllocatorInputError('head load has non-finite components')
    return vector


# Frames a head load may be given in (header.frame_id), both with the T1 axes: 'head_cog'
# (at the head COG, the allocator's own) and 't1' (at the T1 origin, the frame of
# /joint_states). Anything else, the empty name included, is refused.
LOAD_FRAMES = (interface.FRAME_HEAD_COG, interface.FRAME_T1)
ECHO_LIMIT = 64  # characters of an input string repeated in an error message


def capped(text, limit=ECHO_LIMIT):
    """Return repr(text), shortened to about `limit` characters (inputs echoed in errors)."""
    text = str(text)
    return repr(text) if len(text) <= limit else repr(text[:limit]) + f'... ({len(text)} chars)'


def load_at_head_cog(load, frame_id, head_cog):
    """
    Return the head load [F (N); M (N m)] at the head COG from one given in `frame_id`.

    load: 6-vector [F; M], T1 axes; frame_id: one of LOAD_FRAMES ('t1': the moment is about
    the T1 origin, moved to the head COG `head_cog` [m, T1 frame] as M - head_cog x F).
    Raise AllocatorInputError for any other frame.
    """
    load = np.asarray(load, dtype=float)
    if frame_id == 'head_cog':
        return load
    if frame_id == 't1':
        return np.concatenate([load[:3], load[3:] - np.cross(head_cog, load[:3])])
    raise AllocatorInputError(f'frame {capped(frame_id)} is not one of {", ".join(LOAD_FRAMES)} '
                              '(T1 axes; at the head COG or at the T1 origin)')


def safe_norm(vector):
    """Return the 2-norm of `vector` without overflow for entries up to the float maximum."""
    vector = np.asarray(vector, dtype=float)
    largest = float(np.abs(vector).max()) if vector.size else 0.0
    if largest == 0.0:
        return 0.0
    return largest * float(np.linalg.norm(vector / largest))


class BandedSeparableQP:
    """
    Semismooth Newton on the dual of min 1/2 x^T diag(h) x + g^T x, l <= A x <= u, 0 <= x <= c.

    The load-sharing QP has a diagonal Hessian and few general rows (21 or 3) against 258
    variables, so its dual has only one variable per row: for multipliers lam,
    x(lam) = clip((A^T lam - g) / h, 0, c) and the optimality conditions are
    F(lam) = A x - clip(A x - rho lam, l, u) = 0 (lam_i > 0 where a row sits on its lower
    bound, < 0 on its upper bound, 0 inside the band). Each Newton step solves one
    rows x rows system; warm-started from the previous multipliers a slowly varying load
    takes one or two steps. Returns None when it does not converge (then the caller uses
    proxsuite); a returned x satisfies the KKT conditions to `tol` by construction of the
    convergence test.
    """

    def __init__(self, hessian_diagonal, linear, matrix, upper, rho=10.0,
                 compiled=None):
        """
        Store the fixed data (h, g, A, c); the band (l, u) is given to each solve.

        rho [N m per multiplier unit] only weighs the multipliers against the row residuals
        in F; 10 took the fewest iterations on the neck problem (0.1 ... 1000 tried).
        compiled: run the numba iteration (default: whenever numba is importable).
        """
        self.compiled = newton_kernel.available() if compiled is None else bool(compiled)
        if self.compiled and not newton_kernel.available():
            raise ValueError('the compiled Newton iteration needs numba')
        matrix = np.ascontiguousarray(matrix, dtype=float)
        hessian_diagonal = np.ascontiguousarray(hessian_diagonal, dtype=float)
        upper = np.ascontiguousarray(upper, dtype=float)
        self.h, self.a, self.c = hessian_diagonal, matrix, upper
        self.rho = rho
        self.lam = np.zeros(matrix.shape[0])
        self.iterations = 0
        self.full_metric = (matrix / hessian_diagonal) @ matrix.T
        self._full_factor = cho_factor(self.full_metric)
        self._free_target = matrix @ (linear / hessian_diagonal)
        self.inverse_h = 1.0 / hessian_diagonal
        self._diagonal = np.diag_indices(matrix.shape[0])
        self.a_transpose = np.ascontiguousarray(matrix.T)
        # x(lam) before clipping is H^-1 (A^T lam - g): A^T with H^-1 folded in (g's share
        # is kept with g, see the property).
        self._scaled_a_transpose = self.a_transpose * self.inverse_h[:, None]
        self._scaled_a = np.ascontiguousarray(self._scaled_a_transpose.T)
        self.g = linear

    @property
    def g(self):
        """Return the linear cost term (a new one may be assigned)."""
        return self._g

    @g.setter
    def g(self, linear):
        self._g = np.asarray(linear, dtype=float)
        self._scaled_g = self._g * self.inverse_h

    def unbounded_multipliers(self, lower, upper):
        """
        Return the multipliers that put A x at the band's middle if no muscle met a bound.

        x = (A^T lam - g) / h unclipped, so A x = mid gives (A H^-1 A^T) lam = mid + A H^-1 g:
        a start that depends on the load only, not on the previous one.
        """
        return _cholesky_solve(self._full_factor[0],
                               0.5 * (lower + upper) + self._free_target, lower=0)[0]

    def start_from_better(self, lower, upper, candidates=(), last_residual=None):
        """
        Start the next solve from the best of several multiplier vectors.

        The last multipliers, the unbounded ones and `candidates` (e.g. those of similar
        solved loads): the one whose F(lam) for this band is smallest. last_residual: F at
        the last multipliers, if the caller has it already.
        """
        if last_residual is None:
            last_residual = self.residual(self.lam, lower, upper)[0]
        best, best_merit = self.lam, last_residual @ last_residual
        for lam in (self.unbounded_multipliers(lower, upper), *candidates):
            f = self.residual(lam, lower, upper)[0]
            if f @ f < best_merit:
                best, best_merit = lam, f @ f
        self.lam = np.array(best, dtype=float)

    def _clipped_primal(self, lam):
        # minimum(maximum()) is np.clip without its wrapper's cost: this and residual run
        # about 100 times a load on random loads.
        return np.minimum(np.maximum(self._scaled_a_transpose @ lam - self._scaled_g, 0.0),
                          self.c)

    def _free(self, x):
        """Return the mask of variables strictly inside their bounds (x = x(lam))."""
        return (x > 0.0) & (x < self.c)

    def residual(self, lam, lower, upper):
        """Return F(lam), A x(lam) and x(lam)."""
        x = self._clipped_primal(lam)
        w = self.a @ x
        return w - np.minimum(np.maximum(w - self.rho * lam, lower), upper), w, x

    def solve(self, lower, upper, tol=SOLVER_TOLERANCE, max_iter=50):
        """
        Return x (or None) for the band [lower, upper], warm-started from the last solve.

        The compiled iteration (newton_kernel) when numba is there, else solve_reference:
        the same algorithm.
        """
        if not self.compiled:
            return self.solve_reference(lower, upper, tol, max_iter)
        x, lam, iterations, converged = newton_kernel.newton(
            self.lam, self.a_transpose, self._scaled_a, self._scaled_a_transpose,
            self._scaled_g, self.c, self.full_metric, self.rho, _REGULARIZATION,
            LINE_SEARCH_STEPS,
            np.ascontiguousarray(lower, dtype=float), np.ascontiguousarray(upper, dtype=float),
            tol, max_iter)
        if not converged:
            return None
        self.lam, self.iterations = lam, iterations
        return x

    def solve_reference(self, lower, upper, tol=SOLVER_TOLERANCE, max_iter=50):
        """Return x (or None) as solve does, in numpy (the reference of the compiled one)."""
        lam = self.lam.copy()
        f, w, x = self.residual(lam, lower, upper)
        merit = f @ f
        for iteration in range(max_iter):
            if np.abs(f).max() <= tol:
                self.lam, self.iterations = lam, iteration
                return x
            shifted = w - self.rho * lam
            inside = (shifted > lower) & (shifted < upper)
            free_metric = (self.a * (self._free(x) * self.inverse_h)) @ self.a.T
            # Generalized Jacobian of x(lam) on the free variables. A nearly exact Newton step
            # first; if the line search stalls (few muscles free: a near-singular system),
            # the step again with a share of the unconstrained metric added. (Other orders
            # of these trials, and keeping the share that worked, were tried: each left
            # some random loads to the slow proxsuite fallback.)
            for regularization in REGULARIZATION:
                jacobian = np.where(inside[:, None], 0.0,
                                    free_metric + regularization * self.full_metric)
                jacobian[self._diagonal] += np.where(inside, self.rho, 1e-12)
                step, info = _general_solve(jacobian, -f)[2:]
                if info != 0:
                    continue  # singular
                for t in LINE_SEARCH_STEPS:
                    trial = lam + t * step
                    f_t, w_t, x_t = self.residual(trial, lower, upper)
                    if f_t @ f_t < (1.0 - 1e-4 * t) * merit:
                        break
                else:
                    continue
                break
            else:
                return None
            lam, f, w, x, merit = trial, f_t, w_t, x_t, f_t @ f_t
        return None


class SolutionMemory:
    """
    The multipliers of solved loads, to start a new load from those of the most similar.

    Keys are the bands' middles (desired row moments net of the passive ones [N m]), the
    only way a load enters the QP. A ring of `capacity` entries: the newest replace the
    oldest, so the memory follows the loads the allocator is given.
    """

    def __init__(self, rows, capacity=MEMORY_CAPACITY):
        """Hold up to `capacity` (key, multipliers) pairs of `rows` entries each."""
        self.keys = np.zeros((capacity, rows))
        self.multipliers = np.zeros((capacity, rows))
        self.count = 0
        self._next = 0

    def add(self, key, multipliers):
        """Remember the multipliers [scaled cost units] that solved the band around `key`."""
        self.keys[self._next] = key
        self.multipliers[self._next] = multipliers
        self._next = (self._next + 1) % len(self.keys)
        self.count = min(self.count + 1, len(self.keys))

    def nearest(self, key, number=MEMORY_CANDIDATES):
        """Return the multipliers of the (up to) `number` keys nearest to `key` [N m]."""
        if not self.count:
            return []
        distance = np.square(self.keys[:self.count] - key).sum(axis=1)
        closest = np.argpartition(distance, min(number, self.count) - 1)[:number]
        return list(self.multipliers[closest])


class StrengthEnvelope:
    """
    The exact strength limits found so far (the strength LP's), by load direction.

    For a load in a direction whose limit is known, the allocator knows before any solve
    whether the load is inside, at or beyond the strength: at or beyond it, the fast path
    (which cannot settle a load beyond the strength, and at the limit settled some and not
    others) and the LP itself are skipped; the LP is deterministic, so the remembered limit
    and vertex are the ones it would give. A ring of `capacity` entries; thread-safe (the
    allocator node adds the limits its MVC service finds).
    """

    def __init__(self, capacity=ENVELOPE_CAPACITY):
        """Hold up to `capacity` (unit direction, limit, vertex) entries."""
        self.units = np.zeros((capacity, 6))
        self.limits = np.zeros(capacity)
        self.vertices = [None] * capacity
        self.count = 0
        self._next = 0
        self._lock = threading.Lock()

    def add(self, unit, limit, vertex):
        """Remember `limit` [magnitude of the unit load] and the LP's activations there."""
        with self._lock:
            self.units[self._next] = unit
            self.limits[self._next] = limit
            self.vertices[self._next] = np.array(vertex, dtype=float)
            self._next = (self._next + 1) % len(self.limits)
            self.count = min(self.count + 1, len(self.limits))

    def find(self, unit):
        """Return (limit, vertex) of `unit`'s direction (a unit 6-vector), or None."""
        with self._lock:
            if not self.count:
                return None
            cosine = self.units[:self.count] @ unit
            best = int(np.argmax(cosine))
            if cosine[best] < 1.0 - SAME_DIRECTION:
                return None
            return float(self.limits[best]), self.vertices[best]

    def entries(self):
        """Return the remembered (unit, limit, vertex) entries, oldest first."""
        with self._lock:
            order = [(self._next + k) % len(self.limits) for k in range(len(self.limits))]
            return [(self.units[k].copy(), float(self.limits[k]), self.vertices[k])
                    for k in order if self.vertices[k] is not None]


def parse_caps(entries):
    """Return {group: cap} from ['group:cap', ...]; raise AllocatorInputError if malformed."""
    caps = {}
    for entry in entries:
        group, _, value = str(entry).partition(':')
        try:
            caps[group.strip()] = float(value)
        except ValueError:
            raise AllocatorInputError(f"cap {entry!r} is not 'group:value'") from None
    return caps


class MuscleAllocator:
    """Load sharing for one static model, variant, tolerance and set of caps."""

    def __init__(self, static_model, variant='full', tolerance=0.01, caps=None,
                 solver='dual_newton'):
        """
        Set up the QP once.

        variant: 'full' or 't1c7'; tolerance: fraction of |M_des| allowed per row;
        caps: {muscle group: maximal activation in [0, 1]} ('scapular' names the three
        scapular groups of spec section 6); solver: 'dual_newton' (the structured fast
        path, with proxsuite whenever it does not converge) or 'proxqp' (proxsuite only).
        """
        if solver not in SOLVERS:
            raise AllocatorInputError(f'unknown solver {solver!r}; use one of {SOLVERS}')
        self.solver = solver
        if variant not in VARIANTS:
            raise AllocatorInputError(f'unknown variant {variant!r}; use one of '
                                      f'{sorted(VARIANTS)}')
        if not (np.isfinite(tolerance) and 0.0 < tolerance < 1.0):
            raise AllocatorInputError(f'tolerance must be in (0, 1), got {tolerance}')
        self.model = static_model
        self.variant = variant
        self.tolerance = float(tolerance)
        self.upper = self._caps(caps or {})
        rows = VARIANTS[variant] or slice(0, static_model.moment_arms.shape[1])
        self.rows = np.arange(static_model.moment_arms.shape[1])[rows]
        f0 = static_model.max_force / (static_model.sigma_max * static_model.pcsa)
        # J = sum m (0.5 f0 x + f0^2 x^2): sigma_k / sigma_max = f0 x.
        self.cost_linear = 0.5 * static_model.mass * f0
        self.cost_quadratic = static_model.mass * f0 ** 2
        self._scale = 1.0 / self.cost_quadratic.max()  # conditioning of the QP
        self.matrix = (static_model.moment_arms * static_model.max_force[:, None]).T[self.rows]
        self.load_map = static_model.load_map[self.rows]
        self.passive = static_model.passive_moment[self.rows]
        n, m = self.matrix.shape[1], self.matrix.shape[0]
        self.qp = proxsuite.proxqp.dense.QP(n, 0, m, True)
        self.qp.settings.eps_abs = SOLVER_TOLERANCE
        self.qp.settings.eps_rel = 0.0
        self.qp.settings.max_iter = 1000
        # Without the duality-gap test proxsuite can stop early on these narrow bands with a
        # cost 10 % above the optimum (seen against clarabel and daqp).
        self.qp.settings.check_duality_gap = True
        self.qp.settings.eps_duality_gap_abs = 1e-7
        self.qp.settings.eps_duality_gap_rel = 0.0
        self.qp.settings.verbose = False
        hessian = np.diag(2.0 * self.cost_quadratic * self._scale)
        lower, upper = self._band(np.zeros(6))
        self.qp.init(hessian, self.cost_linear * self._scale, None, None, self.matrix, lower,
                     upper, np.zeros(n), self.upper)
        # Warm starting needs a previous result: solve once (proxsuite crashes otherwise).
        self.qp.solve()
        # WARM_START_WITH_PREVIOUS_RESULT returns 'solved' answers up to 14 % above the
        # optimum on this problem (291 of 300 in a slowly varying sequence, checked against
        # clarabel); COLD_START_WITH_PREVIOUS_RESULT (previous x, fresh proximal
        # parameters) was right in 299 of 300 (benchmarks/allocator_speed.py).
        self.qp.settings.initial_guess = PROXQP_GUESS
        self.fast = BandedSeparableQP(2.0 * self.cost_quadratic * self._scale,
                                      self.cost_linear * self._scale, self.matrix, self.upper)
        # The reach of each row with 0 <= x <= caps: a band outside it cannot be met by any
        # activation (a quick proof of infeasibility for loads far beyond the strength).
        self.row_reach = (np.minimum(self.matrix, 0.0) @ self.upper,
                          np.maximum(self.matrix, 0.0) @ self.upper)
        self.memory = SolutionMemory(m)
        self.envelope = StrengthEnvelope()
        # The active-set solver daqp, set up once, for what the fast path does not settle:
        # 2-6 ms on those random loads, where proxsuite took 30-50 ms.
        self.active_set = daqp.Model()
        self._active_set_ready = self.active_set.setup(
            hessian, self.cost_linear * self._scale, np.ascontiguousarray(self.matrix),
            np.concatenate([self.upper, upper]), np.concatenate([np.zeros(n), lower]))[0] >= 0
        self.active_set.settings = {'iter_limit': ACTIVE_SET_ITERATIONS}
        self.last_solver = None

    def warm_up(self, count, seed=0):
        """
        Solve `count` random loads within the strength, to fill the memory of solved loads.

        First (count > 0) every named MVC direction: its exact strength into the strength
        envelope (a protocol's MVC step is then known to be at the limit before it is
        solved), its MVC and 50 % MVC loads solved.

        Directions with normal components of 100 N (horizontal force), 30 N (vertical) and
        3 N m (moments), each at a uniform 5-95 % of its exact strength. Later answers do
        not depend on it (the QP's optimum is unique), only their time. Returns the number
        of loads the fast path solved. About 5 ms a load (the strength LP and the QP).
        """
        if count > 0:
            # The protocol's directions: their limits into the envelope, their MVC and 50 %
            # MVC answers into the memory.
            for name in MVC_DIRECTIONS:
                unit = self.unit_direction(name)
                limit = self.max_scale(unit)
                if limit:
                    for fraction in (1.0, 0.5):
                        self.allocate(*np.split(unit * limit * fraction, 2))
        rng = np.random.default_rng(seed)
        solved = 0
        for _ in range(int(count)):
            direction = rng.normal(size=6) * np.array([100.0, 100.0, 30.0, 3.0, 3.0, 3.0])
            limit = self.max_scale(direction)
            if limit:
                self.allocate(*np.split(direction * limit * rng.uniform(0.05, 0.95), 2))
                solved += self.last_solver == 'dual_newton'
        return solved

    def _caps(self, caps):
        groups = np.array(self.model.muscle_groups)
        upper = np.ones(len(groups))
        for group, cap in caps.items():
            names = SCAPULAR_GROUPS if group == 'scapular' else (group,)
            mask = np.isin(groups, names)
            if not mask.any():
                raise AllocatorInputError(f'unknown muscle group {group!r}')
            if not (np.isfinite(cap) and 0.0 <= cap <= 1.0):
                raise AllocatorInputError(f'cap for {group} must be in [0, 1], got {cap}')
            upper[mask] = np.minimum(upper[mask], cap)
        return upper

    def desired_moments(self, load):
        """Return M_des = N [F; M] over the enforced rows [N m]."""
        return self.load_map @ load

    def band_width(self, load):
        """
        Return the allowed |row residual| [N m] for `load`: tol |M_des|, floored.

        |M_des| is the norm over all 21 joint moments in both variants, so that the T1-C7
        variant is exactly the full problem with rows removed (its strength can only be
        higher).
        """
        return max(self.tolerance * safe_norm(self.model.load_map @ load), TOLERANCE_FLOOR)

    def _band(self, load):
        target = self.desired_moments(load) - self.passive
        width = self.band_width(load)
        return target - width, target + width

    def residual(self, activation, load):
        """Return max |R^T F + M_pas - M_des| over the enforced rows [N m]."""
        return float(np.abs(self.matrix @ activation + self.passive
                            - self.desired_moments(load)).max())

    def cost(self, activation):
        """Return the metabolic cost J [kg] of an activation vector."""
        return float(self.cost_linear @ activation + self.cost_quadratic @ activation ** 2)

    def _solved(self, activation, load):
        return (self.qp.results.info.status == proxsuite.proxqp.PROXQP_SOLVED
                and self.residual(activation, load) <= self.band_width(load)
                + 10 * SOLVER_TOLERANCE)

    def _solve_fast(self, load, thorough=True):
        """
        Try the structured fast path only; return (activation, solved?).

        thorough=False makes only the first attempt (for a load that may be beyond the
        strength, which the strength LP then decides at once).
        """
        lower, upper = self._band(load)
        width = self.band_width(load) + 10 * SOLVER_TOLERANCE
        if np.any(lower > self.row_reach[1]) or np.any(upper < self.row_reach[0]):
            return np.zeros(len(self.upper)), False  # beyond the reach of some row
        # First from the best of: the last multipliers, those that would balance the load with
        # no muscle on a bound, and those of the most similar loads solved before (the
        # memory: for a load unlike the last, a start near its answer); then by
        # continuation from zero through half the load. The Newton iteration can stall where
        # the multipliers put every muscle on a bound (loads that need many muscles at their
        # cap; a plain restart from zero settled none of those on the benchmark's random
        # loads); the half load's multipliers start it inside, and that settled every case
        # the proxsuite fallback had taken. A load beyond the strength costs both attempts
        # before the strength LP answers (9-17 ms at 1.2-10x MVC against 7-10 ms before).
        # A warm start from a load at the strength limit is a poor one for the next load:
        # after a failure the multipliers are reset.
        attempts = [None, CONTINUATION] if thorough else [None]
        activation = None
        for number, stages in enumerate(attempts):
            with np.errstate(over='ignore', invalid='ignore'):  # absurd loads: overflow = fail
                if number:
                    self.fast.lam[:] = 0.0
                else:
                    last = self.fast.residual(self.fast.lam, lower, upper)[0]
                    if np.abs(last).max() > NEAR_LAST * 0.5 * (upper - lower).max():
                        # Not a load like the last (whose multipliers then won in every case
                        # of the benchmark's sequences): look for a better start.
                        self.fast.start_from_better(lower, upper, self.memory.nearest(
                            0.5 * (lower + upper)), last)
                if stages is None:
                    activation = self.fast.solve(lower, upper)
                else:
                    for fraction in stages:
                        activation = self.fast.solve(*self._band(fraction * load))
                        if activation is None:
                            break
            if activation is not None and self.residual(activation, load) <= width:
                self.last_solver = 'dual_newton'
                self.memory.add(0.5 * (lower + upper), self.fast.lam)
                return activation, True
        self.fast.lam[:] = 0.0  # a failed solve leaves a poor warm start
        return activation, False

    def _solve_near_limit(self, load, guess):
        """
        Solve the QP for a load just inside the strength limit (an MVC step).

        The fast path's first attempt, then daqp (whose active set settles these nearly
        pointlike feasible sets in a few ms), then proxsuite warm-started from `guess`.
        """
        activation, solved = self._solve_fast(load, thorough=False)
        if solved:
            return activation, True
        lower, upper = self._band(load)
        activation, solved = self._solve_active_set(lower, upper, load)
        if solved:
            return activation, True
        self.last_solver = 'proxqp'
        self.qp.update(l=lower, u=upper, update_preconditioner=False)
        self.qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
        try:
            self.qp.solve(np.clip(guess, 0.0, self.upper), None, None)
        finally:
            self.qp.settings.initial_guess = PROXQP_GUESS
        activation = np.clip(self.qp.results.x, 0.0, self.upper)
        solved = self._solved(activation, load)
        if solved:
            self.fast.lam = -np.asarray(self.qp.results.z[:len(lower)])
        return activation, solved

    def solve_qp(self, load, fast_tried=False):
        """
        Solve the load-sharing QP for `load`; return (activation, solved?).

        fast_tried: the fast path has just failed on this load (go on from there).
        """
        lower, upper = self._band(load)
        if self.solver == 'dual_newton':
            if not fast_tried:
                activation, solved = self._solve_fast(load)
                if solved:
                    return activation, True
            # No convergence (an infeasible load, or a hard case): the active-set solver,
            # then proxsuite, decide.
            activation, solved = self._solve_active_set(lower, upper, load)
            if solved:
                return activation, True
        self.last_solver = 'proxqp'
        activation, solved = self._solve_proxqp(lower, upper, load)
        if not solved:
            # Very narrow feasible sets (a load within 0.1 % of MVC) can defeat proxsuite's
            # iteration limit; an interior-point method settles them.
            activation, solved = self._solve_interior_point(lower, upper, load)
        elif solved:
            # proxsuite's row multipliers z (H x + g + C^T z = 0, same scaled cost as the fast
            # path) are -lam: seed the fast path with them.
            self.fast.lam = -np.asarray(self.qp.results.z[:len(lower)])
        return activation, solved

    def _solve_active_set(self, lower, upper, load):
        """Solve with daqp from an empty active set; return (activation, solved?)."""
        if not self._active_set_ready:
            return np.zeros(len(self.upper)), False
        self.last_solver = 'daqp'
        n = len(self.upper)
        self.active_set.update(bupper=np.concatenate([self.upper, upper]),
                               blower=np.concatenate([np.zeros(n), lower]),
                               sense=np.zeros(n + len(lower), dtype=np.int32))
        x, _, exitflag, info = self.active_set.solve()
        if exitflag < 1:
            return np.zeros(n), False
        activation = np.clip(x, 0.0, self.upper)
        solved = self.residual(activation, load) <= self.band_width(load) + 10 * SOLVER_TOLERANCE
        if solved:
            # daqp's row multipliers are -lam, as proxsuite's: seed the fast path with them,
            # and remember them (the same load again starts at its answer).
            self.fast.lam = -np.asarray(info['lam'][n:], dtype=float)
            self.memory.add(0.5 * (lower + upper), self.fast.lam)
        return activation, solved

    def _solve_interior_point(self, lower, upper, load):
        self.last_solver = 'clarabel'
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')  # clarabel warns on the infeasible loads it sees
            x = qpsolvers.solve_qp(
                sparse.diags(2.0 * self.cost_quadratic * self._scale, format='csc'),
                self.cost_linear * self._scale,
                sparse.csc_matrix(np.vstack([self.matrix, -self.matrix])),
                np.concatenate([upper, -lower]), lb=np.zeros(len(self.upper)),
                ub=self.upper, solver='clarabel', time_limit=INTERIOR_POINT_TIME_LIMIT)
        if x is None:
            return np.zeros(len(self.upper)), False
        activation = np.clip(x, 0.0, self.upper)
        return activation, self.residual(activation, load) <= (self.band_width(load)
                                                               + 10 * SOLVER_TOLERANCE)

    def _solve_proxqp(self, lower, upper, load):
        self.qp.update(l=lower, u=upper, update_preconditioner=False)
        self.qp.solve()
        activation = np.clip(self.qp.results.x, 0.0, self.upper)
        solved = self._solved(activation, load)
        if not solved:
            # A failed solve leaves a poor warm start: start the next one cold.
            self.qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.NO_INITIAL_GUESS
            self.qp.solve()
            self.qp.settings.initial_guess = PROXQP_GUESS
            activation = np.clip(self.qp.results.x, 0.0, self.upper)
            solved = self._solved(activation, load)
        return activation, solved

    def allocate(self, force, moment):
        """
        Return the Allocation for a head load (force [N], moment [N m] at the head COG).

        Never raises for a load: bad input gives STATUS_INVALID, a load beyond the model's
        strength STATUS_INFEASIBLE with the activations of the largest feasible fraction.
        """
        start = time.perf_counter()
        try:
            load = load_vector(force, moment)
        except AllocatorInputError as error:
            zeros = np.zeros(len(self.upper))
            return Allocation(STATUS_INVALID, zeros, zeros, np.full(6, np.nan), 0.0, 0.0,
                              float('nan'), float('nan'), time.perf_counter() - start,
                              str(error))
        limit = at_limit = None  # the largest feasible scale (and the LP's activations there)
        if self.solver == 'dual_newton':
            # The fast path settles almost every feasible load. When it does not, the strength
            # LP decides before any generic QP solver is tried: those spend seconds (minutes
            # for 1e6 N) proving infeasibility.
            known = self.known_limit(load)
            if known is not None and known[0] <= 1.0 + LIMIT_MARGIN:
                # At or beyond a known limit: answered just inside the limit, below, as the
                # strength LP would have decided after the fast path failed. (At exactly the
                # limit the fast path settled a few directions and failed on most, depending
                # on where it started; answered the same way every time instead.)
                activation, solved = None, False
            else:
                activation, solved = self._solve_fast(load)
            if not solved:
                at_limit = known or self.limit_solution(load, upper_bound=1.0 + LIMIT_MARGIN)
                if at_limit is not None and at_limit[0] > 1.0 + LIMIT_MARGIN:
                    at_limit = (1.0 + LIMIT_MARGIN, at_limit[1])  # as the bounded LP gives
                limit = None if at_limit is None else at_limit[0]
                if limit is not None and limit >= 1.0 + LIMIT_MARGIN - 1e-9:
                    # Clearly inside the strength envelope: a hard case for the fast path.
                    limit = None
                    activation, solved = self.solve_qp(load, fast_tried=True)
                # Within LIMIT_MARGIN of the limit (an MVC step) or beyond it: solved below
                # at MVC_FRACTION of the largest feasible load, where the fast path works.
        else:
            activation, solved = self.solve_qp(load)
        status, scale, message = STATUS_OK, 1.0, ''
        if not solved:
            scale = limit if limit is not None else self.max_scale(load, upper_bound=1.0)
            if scale is None:
                zeros = np.zeros(len(self.upper))
                return Allocation(STATUS_INFEASIBLE, zeros, zeros, load, 0.0, 0.0,
                                  self.residual(zeros, load), self.band_width(load),
                                  time.perf_counter() - start,
                                  'not even the passive load can be balanced with these caps')
            if scale >= 1.0 - 1e-6:
                # At the strength limit the feasible set is (nearly) a point: solve just inside.
                message = (f'load at the strength limit: activations are for '
                           f'{MVC_FRACTION:.1%} of it')
            else:
                status = STATUS_INFEASIBLE
                message = (f"load beyond the model's strength: {100 * scale:.4g} % of it is "
                           f'the largest feasible; activations are for {MVC_FRACTION:.1%} of '
                           'that')
            if at_limit is not None:
                # At or beyond the limit the feasible set at MVC_FRACTION of it is nearly a
                # point: cold, the generic solvers took 20-300 ms (or failed) there. The fast
                # path's one attempt, daqp, then proxsuite warm-started from the strength LP's
                # vertex settle it (_solve_near_limit), beyond the limit as at it: with the
                # fast path alone, whether a load beyond the limit got the optimum or the
                # vertex depended on the loads before it. The vertex itself (feasible, not
                # cost-optimal) is the answer of last resort.
                fraction = min(scale, 1.0) * MVC_FRACTION
                activation, solved = self._solve_near_limit(load * fraction,
                                                            at_limit[1] * MVC_FRACTION)
                if solved:
                    scale = fraction
                else:
                    scale, activation, solved = min(at_limit[0], 1.0), at_limit[1], True
                    self.last_solver = 'lp_vertex'
                    message += ("; activations: the strength LP's vertex at the limit "
                                '(feasible, not cost-optimal)')
            else:
                scale = min(scale, 1.0) * MVC_FRACTION
                activation, solved = self.solve_qp(load * scale)
            if not solved:
                status, message = STATUS_SOLVER_ERROR, message + '; QP failed on the scaled load'
            load_used = load * scale
        else:
            load_used = load
        return Allocation(status, activation, activation * self.model.max_force, load, scale,
                          self.cost(activation), self.residual(activation, load_used),
                          self.band_width(load_used), time.perf_counter() - start, message)

    def known_limit(self, load):
        """
        Return (largest feasible scale, the LP's activations there) of `load`, or None.

        None unless the strength envelope holds the load's direction (also for a zero or
        non-finite load).
        """
        magnitude = safe_norm(load)
        if not (0.0 < magnitude < np.inf):
            return None
        found = self.envelope.find(load / magnitude)
        return None if found is None else (found[0] / magnitude, found[1])

    def max_scale(self, load, upper_bound=None):
        """
        Return the largest s (<= upper_bound) for which s * load is feasible, or None.

        See limit_solution, which also returns the LP's activations there.
        """
        solution = self.limit_solution(load, upper_bound)
        return None if solution is None else solution[0]

    def limit_solution(self, load, upper_bound=None):
        """
        Return (s, activations at s * load) for the largest feasible s (<= upper_bound), or None.

        The exact method: one linear program in (x, s), maximize s subject to the banded
        equilibrium rows (|A x + M_pas - s N w| <= s tol |N w|, floored) and the bounds.
        """
        load = load_vector(load[:3], load[3:])
        # The LP is posed for the unit load (any finite magnitude, no overflow) and its
        # scale converted back.
        magnitude = safe_norm(load)
        if magnitude == 0.0:  # no direction to scale along: feasible or not
            result = self._feasibility_lp(load)
            if result.status != 0:
                return None
            return (float('inf') if upper_bound is None else upper_bound,
                    np.clip(result.x, 0.0, self.upper))
        load = load / magnitude
        if upper_bound is not None:
            upper_bound = upper_bound * magnitude
        direction = self.desired_moments(load)
        width = self.tolerance * np.linalg.norm(self.model.load_map @ load)
        n = self.matrix.shape[1]
        # Rows: A x - s (d + width) <= -M_pas ; -A x + s (d - width) <= M_pas. The band is
        # s tol |N w| without the floor (linear in s); at the loads where a limit is sought
        # the floor (0.01 N m) is far below it.
        a_ub = np.block([[self.matrix, -(direction + width)[:, None]],
                         [-self.matrix, (direction - width)[:, None]]])
        b_ub = np.concatenate([-self.passive, self.passive])
        bounds = [(0.0, u) for u in self.upper] + [(0.0, upper_bound)]
        cost = np.zeros(n + 1)
        cost[-1] = -1.0
        result = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method='highs',
                         options={'time_limit': LP_TIME_LIMIT})
        if result.status != 0:
            return None
        # The LP's activations: a vertex of the feasible set at the limit, clipped onto the
        # bounds against HiGHS's last-digit excursions.
        vertex = np.clip(result.x[:-1], 0.0, self.upper)
        if upper_bound is None or result.x[-1] < upper_bound * (1.0 - 1e-9):
            self.envelope.add(load, float(result.x[-1]), vertex)  # the limit, not the bound
        return float(result.x[-1]) / magnitude, vertex

    def _feasibility_lp(self, load):
        """Return HiGHS's result for 'some activations balance `load` within the band'."""
        lower, upper = self._band(load)
        return linprog(np.zeros(self.matrix.shape[1]),
                       A_ub=np.vstack([self.matrix, -self.matrix]),
                       b_ub=np.concatenate([upper, -lower]),
                       bounds=list(zip(np.zeros(len(self.upper)), self.upper)), method='highs',
                       options={'time_limit': LP_TIME_LIMIT})

    def feasible(self, load):
        """Return True if `load` can be balanced (a feasibility LP, as the stepping method)."""
        return self._feasibility_lp(load).status == 0

    def mvc(self, direction, method='exact', step=None):
        """
        Return (maximal load magnitude [N or N m], Allocation at that load) in `direction`.

        direction: a name of MVC_DIRECTIONS or a 6-vector (normalized here). method 'exact':
        the LP; 'stepping': raise the load by `step` (1 N, or 0.1 N m for pure moments, as
        the paper) until it is no longer feasible, and return the last feasible load.
        """
        unit = self.unit_direction(direction)
        if method == 'exact':
            scale = self.max_scale(unit)
            if scale is None:
                return 0.0, self.allocate(np.zeros(3), np.zeros(3))
        elif method == 'stepping':
            step = step or (1.0 if np.linalg.norm(unit[:3]) > 0 else 0.1)
            scale = 0.0
            while self.feasible(unit * (scale + step)):
                scale += step
        else:
            raise AllocatorInputError(f'unknown MVC method {method!r}')
        at = unit * scale * MVC_FRACTION
        return scale, self.allocate(at[:3], at[3:])

    @staticmethod
    def unit_direction(direction):
        """Return the unit 6-vector of a named MVC direction or of a given load vector."""
        if isinstance(direction, str):
            if direction not in MVC_DIRECTIONS:
                raise AllocatorInputError(f'unknown MVC direction {direction!r}; use one of '
                                          f'{sorted(MVC_DIRECTIONS)}')
            vector = np.array(MVC_DIRECTIONS[direction], dtype=float)
        else:
            vector = load_vector(np.asarray(direction)[:3], np.asarray(direction)[3:])
        norm = np.linalg.norm(vector)
        if norm == 0:
            raise AllocatorInputError('MVC direction must not be zero')
        return vector / norm
