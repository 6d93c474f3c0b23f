"""Load sharing and MVC: KKT conditions, equilibrium, bounds, properties, bad input."""

import dataclasses

from neck_muscle_allocator import allocator, newton_kernel
from neck_muscle_allocator.allocator import AllocatorInputError, MuscleAllocator
from neck_muscle_allocator.static_model import StaticModel
import numpy as np
import pytest

LOADS = [np.array([30.0, 0.0, 0.0, 0.0, 0.0, 0.0]), np.array([-40.0, 20.0, 0.0, 0.0, 0.0, 0.0]),
         np.array([10.0, -15.0, 5.0, 1.0, -0.5, 2.0]), np.zeros(6)]


@pytest.fixture(scope='module')
def model():
    """Load the shipped static model."""
    return StaticModel.load()


@pytest.fixture(scope='module', params=['full', 't1c7'])
def solver(request, model):
    """One allocator per equilibrium variant."""
    return MuscleAllocator(model, request.param)


def kkt_violation(solver, x, load):
    """
    Return the largest violation of the KKT conditions of the load-sharing QP at x.

    Multipliers are recovered independently of the solver, with the signs KKT requires: a
    row inside its band has none; rows on their lower bound get lam >= 0, on their upper
    bound lam <= 0, by a sign-bounded least-squares fit of stationarity on the free
    variables (an unconstrained fit picks one of many multiplier vectors when the active
    rows are degenerate, and that one may have the wrong signs). Reported: stationarity on
    the free variables, and the sign of the bound multipliers at 0 and at the cap.
    """
    from scipy.optimize import lsq_linear
    h = 2.0 * solver.cost_quadratic
    g = solver.cost_linear
    a = solver.matrix
    lower, upper = solver._band(load)
    w = a @ x
    free = (x > 1e-7) & (x < solver.upper - 1e-7)
    gradient = h * x + g
    scale = np.abs(gradient).max()
    slack = 1e-5
    on_lower = w <= lower + slack
    on_upper = w >= upper - slack
    active = on_lower | on_upper
    low = np.where(on_lower[active] & ~on_upper[active], 0.0, -np.inf)
    high = np.where(on_upper[active] & ~on_lower[active], 0.0, np.inf)
    lam = np.zeros(a.shape[0])
    if active.any() and free.any():
        fit = lsq_linear(a[active][:, free].T, gradient[free], bounds=(low, high),
                         tol=1e-12, lsmr_tol='auto')
        lam[active] = fit.x
    violations = [np.abs(a[:, free].T @ lam - gradient[free]).max(initial=0.0) / scale]
    reduced = gradient - a.T @ lam  # = bound multipliers: >= 0 at 0, <= 0 at the cap
    at_zero = x <= 1e-7
    at_cap = x >= solver.upper - 1e-7
    violations.append(max(-reduced[at_zero].min(initial=0.0), 0.0) / scale)
    violations.append(max(reduced[at_cap].max(initial=0.0), 0.0) / scale)
    return max(violations)


@pytest.mark.parametrize('load', LOADS, ids=['flexion', 'ext_left', 'mixed', 'gravity'])
def test_solution_satisfies_kkt_equilibrium_and_bounds(solver, load):
    """Equilibrium rows within 1 % of |M_des| (or the floor), 0 <= x <= 1, KKT to 1e-4."""
    result = solver.allocate(load[:3], load[3:])
    assert result.status == allocator.STATUS_OK, result.message
    x = result.activation
    assert x.min() >= 0.0 and x.max() <= 1.0
    assert result.residual <= result.tolerance + 1e-5
    assert result.tolerance == pytest.approx(max(
        0.01 * np.linalg.norm(solver.model.load_map @ load), allocator.TOLERANCE_FLOOR))
    assert kkt_violation(solver, x, load) < 1e-4


def test_fast_path_equals_proxsuite(model):
    """The structured solver and proxsuite give the same optimum (cost to 1e-5 relative)."""
    fast = MuscleAllocator(model, 'full', solver='dual_newton')
    reference = MuscleAllocator(model, 'full', solver='proxqp')
    for load in LOADS:
        a = fast.allocate(load[:3], load[3:])
        b = reference.allocate(load[:3], load[3:])
        assert a.cost == pytest.approx(b.cost, rel=1e-5)
        assert np.abs(a.activation - b.activation).max() < 1e-3


@pytest.mark.parametrize('name', ['paper', 'atlas'])
def test_fast_path_settles_random_loads_unaided(name):
    """
    Loads unlike the last one, within strength, are settled by the fast path itself.

    The benchmark's random loads (benchmarks/allocator_speed.py) had sent 6-8 % of them to
    proxsuite (35-60 ms each): cold starts that stalled with every muscle on a bound. The
    answer equals proxsuite's, and each is a KKT point of the QP.
    """
    from neck_muscle_allocator.static_model import STATIC_MODEL_FILES
    static = StaticModel.load(STATIC_MODEL_FILES[name])
    fast = MuscleAllocator(static, 'full')
    reference = MuscleAllocator(static, 'full', solver='proxqp')
    rng = np.random.default_rng(7)
    solved = 0
    while solved < 60:
        load = rng.uniform(-1, 1, 6) * np.array([150, 150, 0, 4, 4, 6])
        if not fast.feasible(load):
            continue
        answer = fast.allocate(load[:3], load[3:])
        assert answer.status == allocator.STATUS_OK
        assert fast.last_solver == 'dual_newton', load
        assert kkt_violation(fast, answer.activation, load) < 1e-4
        assert answer.cost == pytest.approx(reference.allocate(load[:3], load[3:]).cost,
                                            rel=1e-5)
        solved += 1


@pytest.mark.skipif(not newton_kernel.available(), reason='numba is not installed')
def test_compiled_newton_iteration_equals_the_numpy_reference(model):
    """
    The compiled fast path (newton_kernel) takes the numpy reference's steps.

    From the same start on the same bands (loads within, at and far beyond the strength, the
    last one overflowing): the same convergence, iteration count and multipliers (to
    rounding), and None where the reference fails.
    """
    solver = MuscleAllocator(model, 'full')
    fast = solver.fast
    assert fast.compiled
    rng = np.random.default_rng(3)
    loads = [rng.normal(size=6) * [100, 100, 30, 3, 3, 3] for _ in range(40)]
    limit = solver.max_scale(loads[0])
    loads += [loads[0] * limit * 0.999, loads[0] * limit * 3.0, loads[0] * 1e200]
    outcomes = set()
    for load in loads:
        lower, upper = solver._band(load)
        start = fast.unbounded_multipliers(lower, upper) if np.isfinite(load).all() else 0.0
        results = []
        for compiled in (True, False):
            fast.lam = np.full(len(lower), 0.0) + start
            fast.compiled = compiled
            with np.errstate(over='ignore', invalid='ignore'):
                x = fast.solve(lower, upper)
            results.append((x, fast.lam.copy(), fast.iterations))
        (x_c, lam_c, it_c), (x_r, lam_r, it_r) = results
        assert (x_c is None) == (x_r is None), load
        outcomes.add(x_c is None)
        if x_c is not None:
            assert it_c == it_r
            np.testing.assert_allclose(lam_c, lam_r, rtol=1e-8, atol=1e-10)
            np.testing.assert_allclose(x_c, x_r, rtol=0, atol=1e-10)
    assert outcomes == {True, False}  # both converged and failed solves were compared


def test_solution_memory_is_a_ring_that_returns_the_nearest():
    """The memory keeps the newest `capacity` entries and returns the nearest keys' values."""
    memory = allocator.SolutionMemory(2, capacity=3)
    assert memory.nearest(np.zeros(2)) == []
    for k in range(5):  # keys (k, 0), multipliers (k, k); entries 0 and 1 are overwritten
        memory.add(np.array([float(k), 0.0]), np.array([float(k), float(k)]))
    assert memory.count == 3
    nearest = memory.nearest(np.array([0.2, 0.0]), number=1)
    np.testing.assert_array_equal(nearest[0], [2.0, 2.0])
    assert sorted(m[0] for m in memory.nearest(np.zeros(2), number=5)) == [2.0, 3.0, 4.0]


def test_answers_do_not_depend_on_the_memory(model):
    """A warmed-up allocator and a fresh one give the same activations (the optimum is one)."""
    warm = MuscleAllocator(model, 'full')
    assert warm.warm_up(20, seed=3) == 20
    assert warm.memory.count >= 20
    fresh = MuscleAllocator(model, 'full')
    rng = np.random.default_rng(11)
    for _ in range(10):
        direction = rng.normal(size=6) * np.array([100, 100, 0, 3, 3, 3])
        load = direction * fresh.max_scale(direction) * 0.6
        a = warm.allocate(load[:3], load[3:])
        b = fresh.allocate(load[:3], load[3:])
        assert a.status == b.status == allocator.STATUS_OK
        assert np.abs(a.activation - b.activation).max() < 1e-4
        assert a.cost == pytest.approx(b.cost, rel=1e-6)


def test_known_limits_answer_as_the_strength_lp_decides(model):
    """
    A load at or beyond a limit the strength envelope holds gets the LP's answer at once.

    Beyond it: the status, scale and activations of an allocator that has to find the limit
    itself. At it (a protocol's MVC step, after the warm-up): the answer for MVC_FRACTION of
    the load, which a fresh allocator gives for that load, every time.
    """
    known = MuscleAllocator(model, 'full')
    known.warm_up(5)
    rng = np.random.default_rng(5)
    for _ in range(4):
        direction = rng.normal(size=6) * np.array([100, 100, 30, 3, 3, 3])
        limit = known.max_scale(direction)
        assert known.known_limit(direction)[0] == pytest.approx(limit, rel=1e-12)
        for factor in (1.5, 1e6):
            load = direction * limit * factor
            a = known.allocate(load[:3], load[3:])
            b = MuscleAllocator(model, 'full').allocate(load[:3], load[3:])
            assert a.status == b.status == allocator.STATUS_INFEASIBLE
            assert a.feasible_scale == pytest.approx(b.feasible_scale, rel=1e-9)
            assert np.abs(a.activation - b.activation).max() < 1e-4
    for name in ('flexion', 'lateral_left', 'axial_rotation_right'):
        unit = known.unit_direction(name)
        load = unit * known.max_scale(unit)
        answers = [known.allocate(load[:3], load[3:]) for _ in range(2)]
        inside = MuscleAllocator(model, 'full').allocate(*np.split(
            load * allocator.MVC_FRACTION, 2))
        for answer in answers:
            assert answer.status == allocator.STATUS_OK
            assert answer.feasible_scale == allocator.MVC_FRACTION
            assert 'strength limit' in answer.message
            assert np.abs(answer.activation - inside.activation).max() < 1e-4


def test_strength_envelope_matches_one_direction_only():
    """Only the same direction (to rounding) shares a limit; the ring keeps the newest."""
    envelope = allocator.StrengthEnvelope(capacity=3)
    assert envelope.find(np.eye(6)[0]) is None
    envelope.add(np.eye(6)[0], 150.0, np.ones(4))
    assert envelope.find(np.eye(6)[0])[0] == 150.0
    tilted = np.array([1.0, 2e-6, 0, 0, 0, 0]) / np.linalg.norm([1.0, 2e-6])
    assert envelope.find(tilted) is None  # 1 - cos = 2e-12
    for k in range(1, 4):
        envelope.add(np.eye(6)[k], 10.0 * k, np.zeros(4))
    assert envelope.find(np.eye(6)[0]) is None  # the oldest, replaced
    assert [limit for _, limit, _ in envelope.entries()] == [10.0, 20.0, 30.0]


def test_active_set_fallback_gives_the_optimum(model, monkeypatch):
    """
    When the fast path gives up, daqp answers with the same optimum and multipliers.

    References: the fast path itself (a KKT point to 1e-6) to 1e-6 of the cost, proxsuite
    (warm-started from load to load, it stops up to 1e-5 above) to 1e-5.
    """
    fast = MuscleAllocator(model, 'full')
    exact = MuscleAllocator(model, 'full')
    reference = MuscleAllocator(model, 'full', solver='proxqp')
    monkeypatch.setattr(fast.fast, 'solve', lambda lower, upper: None)
    for load in LOADS:
        answer = fast.allocate(load[:3], load[3:])
        assert fast.last_solver == 'daqp'
        assert answer.status == allocator.STATUS_OK
        assert kkt_violation(fast, answer.activation, load) < 1e-4
        assert answer.cost == pytest.approx(exact.allocate(load[:3], load[3:]).cost, rel=1e-6)
        assert answer.cost == pytest.approx(reference.allocate(load[:3], load[3:]).cost,
                                            rel=1e-5)
        # The multipliers daqp leaves solve the fast path's equations for this load.
        lower, upper = fast._band(load)
        assert np.abs(fast.fast.residual(fast.fast.lam, lower, upper)[0]).max() < 1e-6


def test_homogeneous_problem_scales_exactly(model):
    """
    Without gravity and the linear cost term, x(s w) = s x(w): the same pattern family.

    With gravity (M_pas) and the linear term the pattern changes with s, as it should.
    """
    plain = dataclasses.replace(model, passive_moment=np.zeros_like(model.passive_moment))
    solver = MuscleAllocator(plain, 'full')
    solver.cost_linear[:] = 0.0
    solver.fast.g = solver.cost_linear * solver._scale
    solver.qp.update(g=solver.fast.g)
    load = np.array([40.0, 10.0, 0.0, 0.0, 0.0, 1.0])
    base = solver.allocate(load[:3], load[3:]).activation
    for s in (0.5, 1.5):
        # The premise: no activation reaches its cap of 1 at s (the cap does not scale).
        assert s * base.max() < 0.95
        scaled = solver.allocate(s * load[:3], s * load[3:]).activation
        np.testing.assert_allclose(scaled, s * base, atol=1e-5)


def _mirror_load(load):
    return load * np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


def test_mirrored_loads_give_mirrored_activations(solver):
    """Left/right mirror image of the load -> _r and _l activations swap (1e-5)."""
    names = solver.model.muscle_names
    swap = [names.index(n[:-2] + ('_l' if n.endswith('_r') else '_r')) for n in names]
    load = np.array([25.0, 30.0, 0.0, 0.5, 0.0, 1.5])
    x = solver.allocate(load[:3], load[3:]).activation
    y = solver.allocate(*np.split(_mirror_load(load), 2)).activation
    np.testing.assert_allclose(y, x[swap], atol=1e-5)


def test_load_beyond_strength_gives_closest_feasible(model):
    """A load 5x MVC: INFEASIBLE, the largest feasible fraction, valid activations for it."""
    solver = MuscleAllocator(model, 'full')
    limit, _ = solver.mvc('flexion')
    result = solver.allocate([5.0 * limit, 0.0, 0.0], [0.0, 0.0, 0.0])
    assert result.status == allocator.STATUS_INFEASIBLE
    # The largest feasible fraction: solved at MVC_FRACTION of it by the fast path, or the
    # strength LP's own activations at the limit itself.
    assert 0.2 * allocator.MVC_FRACTION * (1 - 1e-4) <= result.feasible_scale <= 0.2 * (1 + 1e-4)
    assert result.residual <= result.tolerance + 1e-5
    assert 0.0 <= result.activation.min() and result.activation.max() <= 1.0


@pytest.mark.parametrize('force, moment', [([np.nan, 0, 0], [0, 0, 0]),
                                           ([0, 0, 0], [0, np.inf, 0]),
                                           ([1, 2], [0, 0, 0]), (['a', 0, 0], [0, 0, 0])])
def test_bad_loads_are_invalid_not_exceptions(model, force, moment):
    """NaN, infinite, short or non-numeric loads -> STATUS_INVALID with a reason."""
    result = MuscleAllocator(model, 'full').allocate(force, moment)
    assert result.status == allocator.STATUS_INVALID
    assert result.message


def test_caps_hold(model):
    """Scapular muscles capped at 30 % never exceed it; a cap of 0 switches them off."""
    groups = np.array(model.muscle_groups)
    scapular = np.isin(groups, allocator.SCAPULAR_GROUPS)
    load = np.array([-150.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    for cap in (0.3, 0.0):
        solver = MuscleAllocator(model, 'full', caps={'scapular': cap})
        result = solver.allocate(load[:3], load[3:])
        assert result.status == allocator.STATUS_OK
        assert result.activation[scapular].max() <= cap + 1e-9


def test_bad_settings_are_refused(model):
    """Unknown variant, group, solver or a tolerance outside (0, 1) raise clearly."""
    with pytest.raises(AllocatorInputError, match='variant'):
        MuscleAllocator(model, 'c3')
    with pytest.raises(AllocatorInputError, match='muscle group'):
        MuscleAllocator(model, caps={'biceps': 0.5})
    with pytest.raises(AllocatorInputError, match='solver'):
        MuscleAllocator(model, solver='magic')
    with pytest.raises(AllocatorInputError, match='tolerance'):
        MuscleAllocator(model, tolerance=float('nan'))


@pytest.mark.parametrize('direction', ['flexion', 'lateral_left', 'axial_rotation_right'])
def test_exact_and_stepping_mvc_agree_to_the_step(solver, direction):
    """The LP limit L and the stepping limit S satisfy 0 <= L - S < step (1 N or 0.1 N m)."""
    exact, at_limit = solver.mvc(direction, 'exact')
    stepped, _ = solver.mvc(direction, 'stepping')
    step = 0.1 if direction.startswith('axial') else 1.0
    assert 0.0 <= exact - stepped < step
    assert at_limit.status == allocator.STATUS_OK
    # Just above the limit nothing is feasible.
    assert not solver.feasible(solver.unit_direction(direction) * exact * 1.001)


def test_full_equilibrium_is_not_stronger_than_t1c7(model):
    """Enforcing all 21 rows can only lower the strength (the paper's central finding)."""
    full, simple = MuscleAllocator(model, 'full'), MuscleAllocator(model, 't1c7')
    for direction in allocator.MVC_DIRECTIONS:
        assert full.mvc(direction)[0] <= simple.mvc(direction)[0] + 1e-6


@pytest.mark.parametrize('magnitude', [1e4, 1e6, 1e30, 1e155, 1e200])
def test_absurd_loads_are_infeasible_with_the_mvc_answer(model, magnitude):
    """
    Any finite load far beyond strength: INFEASIBLE, its feasible part is the MVC.

    Above about 1e155 N the squared norms overflowed and the answer was a false OK with zero
    activations; 1e6 N kept the generic solvers busy for a minute (issue 11).
    """
    solver = MuscleAllocator(model, 'full')
    unit = solver.unit_direction('extension')
    limit = solver.mvc('extension')[0]
    answer = solver.allocate(unit[:3] * magnitude, unit[3:])
    assert answer.status == allocator.STATUS_INFEASIBLE
    feasible = answer.feasible_scale * magnitude
    assert allocator.MVC_FRACTION * limit * (1 - 1e-6) <= feasible <= limit * (1 + 1e-6)
    assert np.all(np.isfinite(answer.activation)) and answer.activation.max() > 0.5
    assert answer.residual <= answer.tolerance + 1e-5
    assert solver.last_solver != 'clarabel'  # decided by the LP, not the generic solvers


def test_loads_in_the_t1_frame_are_moved_to_the_head_cog(model):
    """A force at the T1 origin is the same force plus p_cog x F less moment at the COG."""
    cog = model.head_cog
    at_t1 = np.array([40.0, -10.0, 5.0, 0.5, 1.0, -0.2])
    at_cog = allocator.load_at_head_cog(at_t1, 't1', cog)
    assert np.allclose(at_cog[:3], at_t1[:3])
    # Same moment about any point: about the T1 origin, the COG load gives back at_t1.
    assert np.allclose(at_cog[3:] + np.cross(cog, at_cog[:3]), at_t1[3:])
    assert np.array_equal(allocator.load_at_head_cog(at_t1, 'head_cog', cog), at_t1)
    solver = MuscleAllocator(model, 'full')
    a = solver.allocate(at_cog[:3], at_cog[3:])
    assert a.status == allocator.STATUS_OK


@pytest.mark.parametrize('frame', ['', 'world', 'x' * 10 ** 6])
def test_unknown_frames_are_refused_with_a_short_reason(frame):
    """Empty, unknown or huge frame names: AllocatorInputError, the name capped."""
    with pytest.raises(AllocatorInputError, match='is not one of head_cog, t1') as error:
        allocator.load_at_head_cog(np.zeros(6), frame, np.zeros(3))
    assert len(str(error.value)) < 200


@pytest.mark.skipif(not newton_kernel.available(), reason='numba is not installed')
def test_kernel_compiles_without_a_writable_cache(monkeypatch):
    """Where numba cannot cache (no writable location), the kernel is compiled uncached."""
    import numba
    calls = []
    real_njit = numba.njit

    def njit(**options):
        calls.append(options.get('cache', False))
        if options.get('cache'):
            raise RuntimeError('cannot cache function: no locator available')
        return real_njit(**options)

    monkeypatch.setattr(numba, 'njit', njit)

    def add(a, b):
        return a + b

    compiled = newton_kernel._jit(add)
    assert calls == [True, False]
    assert compiled(2.0, 3.0) == 5.0
