"""Box-constrained QP with a banded Hessian, solved exactly in O(n) per iteration.

    min ½ pᵀHp + gᵀp   s.t.   l ≤ p ≤ u          (H symmetric positive definite, bandwidth k)

This is the shape of each axis of the obstacle MPC (eq. 19/20 in the B-spline control points of
:mod:`.bspline`: H = Fxᵀ diag(a) Fx + ρ FjᵀFj has bandwidth 3, the bound of eq. 19 and the
overshoot cap are bounds on the variables). A dense solver (DAQP) factorises the N×N matrix:
O(N²)–O(N³) per tick, 31× from N = 50 to 300 (``benchmarks/smoother_tick.py``). No solver on the
package registries here exploits a band with box constraints exactly (PIQP's interior point,
tried: plans up to 13 mm from the optimum at ρ ≈ 1e7), so the outer loop is written here and every
linear solve is a banded Cholesky factorisation (:mod:`.banded_cholesky`: LAPACK's ``pbsv``
arithmetic in one fixed order, so that the plans do not depend on the CPU's BLAS kernel).

Method: the primal-dual active set (semismooth Newton) method of Hintermüller, Ito and Kunisch
(SIAM J. Optim. 13(3), 2002). With a partition of the variables into L (at l), U (at u) and F:

    p_L = l_L,  p_U = u_U,  H_FF p_F = -(g + H p_fixed)_F         (a banded solve: H_FF keeps the band)
    λ = -(H p + g),   y = p + λ / diag(H)
    L' = {y < l},  U' = {y > u},  F' = the rest

When the partition repeats, p is the exact optimum (KKT: p_F ∈ [l, u] because y_F = p_F, and the
multipliers on L and U have the right sign). PDAS converges in a few iterations from a warm
partition (the previous one shifted by a step) but is only guaranteed for M-matrices; when it has
not converged after ``max_iter`` iterations the result says so and the caller uses its fallback.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np

from .banded_cholesky import solve_in_place

LOWER, FREE, UPPER = -1, 0, 1


class BoxResult(NamedTuple):
    ok: bool
    x: np.ndarray | None
    partition: np.ndarray | None    # (n,) LOWER / FREE / UPPER per variable
    iterations: int


def band_of(H_diagonals: list[np.ndarray]) -> np.ndarray:
    """Upper banded storage (k+1, n) of a symmetric matrix from its diagonals 0..k (diagonal d
    has n - d entries): ``ab[k - d, j] = H[j - d, j]``, as ``solveh_banded`` takes it."""
    k, n = len(H_diagonals) - 1, H_diagonals[0].size
    ab = np.zeros((k + 1, n))
    for d, diag in enumerate(H_diagonals):
        ab[k - d, d:] = diag
    return ab


def dense_of(ab: np.ndarray) -> np.ndarray:
    """The symmetric matrix of an upper banded storage (the inverse of :func:`band_of`)."""
    k, n = ab.shape[0] - 1, ab.shape[1]
    H = np.diag(ab[k])
    for d in range(1, k + 1):
        i = np.arange(n - d)
        H[i, i + d] = H[i + d, i] = ab[k - d, d:]
    return H


def band_matvec(ab: np.ndarray, x: np.ndarray) -> np.ndarray:
    """H x for H in upper banded storage."""
    k = ab.shape[0] - 1
    y = ab[k] * x
    for d in range(1, k + 1):
        h = ab[k - d, d:]
        y[:-d] += h * x[d:]
        y[d:] += h * x[:-d]
    return y


def sub_band(ab: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Banded storage of the principal submatrix H[idx][:, idx] (idx increasing): it keeps the
    bandwidth, and its entry (i, j) is H's entry of distance idx[j] - idx[i] (zero beyond k)."""
    k, m = ab.shape[0] - 1, idx.size
    if m and idx[-1] - idx[0] == m - 1:  # a run of variables: the band's own columns (the top
        return ab[:, idx[0]:idx[0] + m]  # left corner, outside the submatrix, is never read)
    out = np.zeros((k + 1, m))
    out[k] = ab[k, idx]
    for d in range(1, min(k, m - 1) + 1):
        dist = idx[d:] - idx[:-d]
        near = dist <= k
        out[k - d, d:][near] = ab[k - dist[near], idx[d:][near]]
    return out


def _solve(ab: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """H x = rhs by the banded Cholesky factorisation (:mod:`.banded_cholesky`, on copies)."""
    x = np.array(rhs, dtype=float)
    if not solve_in_place(np.array(ab, dtype=float), ab.shape[1], x):
        raise np.linalg.LinAlgError("not positive definite")
    return x


def solve_box_qp(ab: np.ndarray, g: np.ndarray, l: np.ndarray, u: np.ndarray,
                 partition: np.ndarray | None = None, max_iter: int = 30,
                 tol: float = 1e-12) -> BoxResult:
    """The optimum of the box QP (module docstring) from the start ``partition`` (all free when
    None). ``l`` may hold -inf and ``u`` +inf (no bound); l ≤ u is required. A variable with
    l = u is fixed and never free. ``tol`` (relative to the bound) is a hysteresis on the
    partition rule, so that rounding cannot flip a degenerate variable (on its bound with a zero
    multiplier) back and forth: entering L takes y < l - tol, staying in L y < l + tol (U alike).

    By the compiled loop (:mod:`.compiled_box_qp`) when numba is installed, else by
    :func:`solve_box_qp_reference`: the same iterates either way."""
    kernel = _compiled()
    if kernel is None:
        return solve_box_qp_reference(ab, g, l, u, partition, max_iter, tol)
    n = g.size
    part = np.zeros(n, dtype=np.int8) if partition is None else partition.astype(np.int8)
    x = np.empty(n)
    status, it = kernel.solve(_plain(ab), _plain(g), _plain(l), _plain(u), part, int(max_iter),
                              float(tol), x)
    if status == kernel.CONVERGED:
        return BoxResult(True, x, part, it)
    if status == kernel.NOT_FINITE:
        return BoxResult(False, x, part, it)
    return BoxResult(False, None, None, it)


def _plain(a) -> np.ndarray:
    """``a`` as the array type the loop was compiled for (float64, C order, writeable: numba
    compiles a read-only array as another type, which would compile again in the middle of a
    run), copied only when it is not one."""
    if isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous \
            and a.flags.writeable:
        return a
    return np.array(a, dtype=float, order="C")


_KERNEL: list = []


def _compiled():
    """The compiled module, or None without numba: imported, and its loop compiled (or loaded
    from numba's cache: ≈ 4 s the first time in a fresh clone, ≈ 0.5 s with the import after)
    by one solve of a 2-variable problem, on the first call (:func:`warm_up`). Any failure to
    import or compile it (a broken numba) leaves the NumPy
    loop in use, with a warning."""
    if not _KERNEL:
        kernel = None
        try:
            from . import compiled_box_qp as kernel   # lazy: numba is optional
            x = np.empty(2)
            kernel.solve(np.array([[0.0, -1.0], [2.0, 2.0]]), np.ones(2), np.zeros(2),
                         np.full(2, np.inf), np.zeros(2, np.int8), 5, 1e-12, x)
        except ImportError:
            kernel = None
        except Exception as exc:  # noqa: BLE001 - the reference loop is always there
            warnings.warn(f"the compiled box-QP loop is not used ({type(exc).__name__}: {exc}); "
                          "the NumPy loop solves instead", RuntimeWarning, stacklevel=2)
            kernel = None
        _KERNEL.append(kernel)
    return _KERNEL[0]


def warm_up() -> bool:
    """Compile the loop before the first real solve (a node pays it at start-up, not in its
    first answer); True if the compiled loop is used."""
    return _compiled() is not None


def solve_box_qp_reference(ab: np.ndarray, g: np.ndarray, l: np.ndarray, u: np.ndarray,
                           partition: np.ndarray | None = None, max_iter: int = 30,
                           tol: float = 1e-12) -> BoxResult:
    """:func:`solve_box_qp` with NumPy (the reference of the compiled loop). A NaN bound: no
    point (nothing is solved)."""
    if np.isnan(l).any() or np.isnan(u).any():
        return BoxResult(False, None, None, 0)
    n = g.size
    fixed = l == u
    part = np.zeros(n, dtype=np.int8) if partition is None else partition.astype(np.int8)
    part[fixed] = LOWER
    dinv = 1.0 / ab[-1]
    eps_l = tol * (1.0 + np.abs(np.where(np.isfinite(l), l, 0.0)))
    eps_u = tol * (1.0 + np.abs(np.where(np.isfinite(u), u, 0.0)))
    for it in range(1, max_iter + 1):
        x = np.where(part == LOWER, l, np.where(part == UPPER, u, 0.0))
        free = np.flatnonzero(part == FREE)
        if free.size:
            rhs = -(g + band_matvec(ab, x))[free]
            try:
                x[free] = _solve(sub_band(ab, free), rhs)
            except np.linalg.LinAlgError:
                return BoxResult(False, None, None, it)
        y = x - (g + band_matvec(ab, x)) * dinv
        at_l = y < l + np.where(part == LOWER, eps_l, -eps_l)
        at_u = y > u - np.where(part == UPPER, eps_u, -eps_u)
        new = np.where(at_l, LOWER, np.where(at_u, UPPER, FREE)).astype(np.int8)
        new[fixed] = LOWER
        if np.array_equal(new, part):      # x_F is in [l, u] up to rounding: clipped onto it
            return BoxResult(bool(np.all(np.isfinite(x))), np.clip(x, l, u), part, it)
        part = new
    return BoxResult(False, None, None, max_iter)

