"""
The fast path's semismooth Newton iteration compiled with numba (no ROS, no rclpy).

The same algorithm as BandedSeparableQP.solve_reference (allocator.py), step for step: the
generalized Newton step on F(lam) = A x(lam) - clip(A x(lam) - rho lam, l, u) = 0, with
x(lam) = clip((A^T lam - g) / h, 0, c), the shares of the unconstrained metric tried in
turn when a backtracking line search on |F|^2 stalls. Why compiled: the problem is small
(21 or 24 rows, 258 muscles), so in numpy each iteration was about twenty array calls of a
few microseconds each, and a hard random load took 20-50 iterations (5-15 ms); here an
iteration costs what its arithmetic costs. The free-muscle metric A diag(free / h) A^T is
summed over the free muscles only (usually 30-90 of 258).

`available()` says whether numba is importable; without it, or with the environment
variable NECK_NEWTON_KERNEL=0 (for a comparison in the same install), the allocator runs the
numpy reference (the answers are the same, only slower).
"""

import os

import numpy as np

try:
    import numba
except ImportError:  # the numpy reference then runs instead
    numba = None
if os.environ.get('NECK_NEWTON_KERNEL', '1') == '0':
    numba = None


def available():
    """Return True when the compiled iteration can be used."""
    return numba is not None


def _jit(function):
    if numba is None:
        return function
    # cache=True: compiled once (about 6 s), then loaded from __pycache__ next to this file
    # or numba's user cache directory. Where neither can be written (a read-only install and
    # home), numba refuses to cache: then compiled in each process instead, at its first
    # solve.
    try:
        return numba.njit(cache=True, nogil=True)(function)
    except RuntimeError:
        return numba.njit(nogil=True)(function)


@_jit
def _evaluate(lam, scaled_a, scaled_g, upper_x, a_transpose, rho, lower, upper, x, w, f):
    """
    Fill x(lam), w = A x and F(lam) in place; return |F|^2 and max |F|.

    Both products as sums of contiguous rows (A / h row by row, then A^T's rows of the
    muscles that are on, usually a fifth of them), which the compiler vectorizes.
    """
    rows, n = scaled_a.shape
    for k in range(n):
        x[k] = -scaled_g[k]
    for i in range(rows):
        weight = lam[i]
        for k in range(n):
            x[k] += weight * scaled_a[i, k]
    for k in range(n):
        x[k] = min(max(x[k], 0.0), upper_x[k])
    w[:] = 0.0
    for k in range(n):
        if x[k] != 0.0:
            for i in range(rows):
                w[i] += x[k] * a_transpose[k, i]
    merit = 0.0
    largest = 0.0
    for i in range(rows):
        shifted = min(max(w[i] - rho * lam[i], lower[i]), upper[i])
        f[i] = w[i] - shifted
        merit += f[i] * f[i]
        size = abs(f[i])
        if size != size:
            largest = np.inf  # NaN (an absurd load overflowed): never converged
        elif size > largest:
            largest = size
    return merit, largest


@_jit
def _solve_linear(matrix, rhs, out):
    """Solve matrix out = rhs by LU with partial pivoting; False if a pivot is exactly 0."""
    m = matrix.copy()
    b = rhs.copy()
    size = b.shape[0]
    for col in range(size):
        pivot = col
        for row in range(col + 1, size):
            if abs(m[row, col]) > abs(m[pivot, col]):
                pivot = row
        if m[pivot, col] == 0.0:
            return False
        if pivot != col:
            for j in range(size):
                m[col, j], m[pivot, j] = m[pivot, j], m[col, j]
            b[col], b[pivot] = b[pivot], b[col]
        for row in range(col + 1, size):
            factor = m[row, col] / m[col, col]
            if factor != 0.0:
                for j in range(col, size):
                    m[row, j] -= factor * m[col, j]
                b[row] -= factor * b[col]
    for row in range(size - 1, -1, -1):
        total = b[row]
        for j in range(row + 1, size):
            total -= m[row, j] * out[j]
        out[row] = total / m[row, row]
    return True


@_jit
def newton(lam, a_transpose, scaled_a, scaled_a_transpose, scaled_g, upper_x, full_metric,
           rho, regularization, steps, lower, upper, tol, max_iter):
    """
    Run the iteration from `lam` (rows,) for the band [lower, upper] [N m].

    a_transpose: (n, rows) the constraint matrix transposed; scaled_a: (rows, n) A / h (h the
    Hessian diagonal); scaled_a_transpose: its transpose; scaled_g: g / h; upper_x: c;
    full_metric: A H^-1 A^T; rho: multiplier weight;
    regularization: the metric shares tried in turn; steps: the line search's step lengths
    (descending). Returns (x, lam, iterations, converged).
    """
    n, rows = a_transpose.shape
    lam = lam.copy()
    x = np.empty(n)
    w = np.empty(rows)
    f = np.empty(rows)
    x_t = np.empty(n)
    w_t = np.empty(rows)
    f_t = np.empty(rows)
    trial = np.empty(rows)
    step = np.empty(rows)
    rhs = np.empty(rows)
    metric = np.empty((rows, rows))
    jacobian = np.empty((rows, rows))
    inside = np.empty(rows, dtype=np.bool_)
    merit, largest = _evaluate(lam, scaled_a, scaled_g, upper_x, a_transpose, rho, lower,
                               upper, x, w, f)
    for iteration in range(max_iter):
        if largest <= tol:
            return x, lam, iteration, True
        for i in range(rows):
            shifted = w[i] - rho * lam[i]
            inside[i] = shifted > lower[i] and shifted < upper[i]
            rhs[i] = -f[i]
        # A diag(free / h) A^T: a rank-one term a_k (a_k / h_k)^T per free muscle.
        metric[:, :] = 0.0
        for k in range(n):
            if x[k] > 0.0 and x[k] < upper_x[k]:
                for i in range(rows):
                    weight = a_transpose[k, i]
                    if weight != 0.0:
                        for j in range(rows):
                            metric[i, j] += weight * scaled_a_transpose[k, j]
        accepted = False
        for share in regularization:
            for i in range(rows):
                for j in range(rows):
                    jacobian[i, j] = 0.0 if inside[i] else metric[i, j] + share * full_metric[i, j]
                jacobian[i, i] += rho if inside[i] else 1e-12
            if not _solve_linear(jacobian, rhs, step):
                continue  # singular: the next share
            for t in steps:
                for i in range(rows):
                    trial[i] = lam[i] + t * step[i]
                merit_t, largest_t = _evaluate(trial, scaled_a, scaled_g, upper_x,
                                               a_transpose, rho, lower, upper, x_t, w_t, f_t)
                if merit_t < (1.0 - 1e-4 * t) * merit:
                    accepted = True
                    break
            if accepted:
                break
        if not accepted:
            return x, lam, iteration, False
        lam[:] = trial
        x[:] = x_t
        w[:] = w_t
        f[:] = f_t
        merit, largest = merit_t, largest_t
    return x, lam, max_iter, False


def compile_now():
    """
    Compile (or load from the cache) the iteration on a two-row problem; return True if done.

    The bootstrap calls this once after a build, so that no node pays the compilation
    (about 6 s) on its first load: `python -m neck_muscle_allocator.newton_kernel`.
    """
    if numba is None:
        return False
    a_transpose = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    scaled = np.ascontiguousarray(a_transpose)
    newton(np.zeros(2), a_transpose, np.ascontiguousarray(scaled.T), scaled, np.zeros(3),
           np.ones(3), a_transpose.T @ a_transpose, 10.0, np.array([1e-9]),
           0.5 ** np.arange(10), np.full(2, 0.1), np.full(2, 0.2), 1e-6, 50)
    return True


if __name__ == '__main__':
    print('neck_muscle_allocator.newton_kernel: '
          + ('compiled' if compile_now() else 'numba is not installed: the numpy reference runs'))
