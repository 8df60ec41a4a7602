"""The banded box QP's active-set loop compiled (numba, optional): :func:`solve` is
:func:`.banded_box_qp.solve_box_qp_reference` line for line, each linear solve the same banded
Cholesky loop (:func:`.banded_cholesky.solve_in_place`, compiled here, run as Python there) on the
same numbers, and every sum in the same order, so both give the same iterates: the same
partitions, iterations and x (test_smoother_banded.py checks it on random problems).

Why: a PDAS iteration at N = 150 costs ≈ 100 µs of NumPy calls (the band's matrix-vector
products, the sub-band of the free set, the partition rule) around the banded factorisation;
compiled, ≈ 19 µs (``benchmarks/smoother_tick.py`` measures the smoother tick with and without
it). :mod:`.banded_box_qp` uses this module when numba is installed. numba's cache follows this
file only: a change of :mod:`.banded_cholesky` needs this file touched (or the cache in
``__pycache__`` removed) to be compiled in.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .banded_cholesky import solve_in_place

LOWER, FREE, UPPER = -1, 0, 1
CONVERGED, NOT_CONVERGED, FACTORISATION_FAILED, NOT_FINITE, NAN_BOUND = 1, 0, -1, -2, -3

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")
_cholesky = _jit(solve_in_place)


@_jit
def _matvec(ab, x, y):
    """y = H x for H in upper banded storage, each y_i summed as band_matvec sums it (the
    diagonal, then per distance d the entry above, then the one below)."""
    k, n = ab.shape[0] - 1, x.size
    for i in range(n):
        y[i] = ab[k, i] * x[i]
    for d in range(1, k + 1):
        for i in range(n - d):
            y[i] += ab[k - d, i + d] * x[i + d]
        for i in range(n - d):
            y[i + d] += ab[k - d, i + d] * x[i]


@_jit
def _factor_solve(ab, free, m, rhs, band):
    """rhs := H[free, free]^-1 rhs (the first m entries), as banded_box_qp._solve: the sub-band of
    the free set copied into ``band`` (its column j, row k - d: the entry at distance d), then
    factorised there. False if the matrix is not positive definite."""
    k = ab.shape[0] - 1
    for j in range(m):
        band[k, j] = ab[k, free[j]]
        for d in range(1, k + 1):
            dist = free[j] - free[j - d] if j >= d else k + 1
            band[k - d, j] = ab[k - dist, free[j]] if dist <= k else 0.0
    return _cholesky(band, m, rhs)


@_jit
def solve(ab, g, l, u, part, max_iter, tol, x):
    """The box QP from the start partition ``part`` (int8, rewritten: the final partition),
    x the optimum clipped onto [l, u] when converged. Returns (status, iterations): CONVERGED,
    NOT_FINITE (converged on a non-finite x), NOT_CONVERGED in max_iter, FACTORISATION_FAILED
    (H on the free set not positive definite), NAN_BOUND (a bound is NaN: nothing solved), as
    banded_box_qp.solve_box_qp_reference."""
    k, n = ab.shape[0] - 1, g.size
    for i in range(n):
        if l[i] != l[i] or u[i] != u[i]:
            return NAN_BOUND, 0
    fixed = np.empty(n, np.bool_)
    eps_l, eps_u, dinv = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        fixed[i] = l[i] == u[i]
        if fixed[i]:
            part[i] = LOWER
        dinv[i] = 1.0 / ab[k, i]
        eps_l[i] = tol * (1.0 + (abs(l[i]) if math.isfinite(l[i]) else 0.0))
        eps_u[i] = tol * (1.0 + (abs(u[i]) if math.isfinite(u[i]) else 0.0))
    hx, rhs = np.empty(n), np.empty(n)
    free = np.empty(n, np.int64)
    new = np.empty(n, np.int8)
    band = np.empty((k + 1, n))
    for it in range(1, max_iter + 1):
        m = 0
        for i in range(n):
            if part[i] == LOWER:
                x[i] = l[i]
            elif part[i] == UPPER:
                x[i] = u[i]
            else:
                x[i] = 0.0
                free[m] = i
                m += 1
        if m:
            _matvec(ab, x, hx)
            for j in range(m):
                rhs[j] = -(g[free[j]] + hx[free[j]])
            if not _factor_solve(ab, free, m, rhs, band):
                return FACTORISATION_FAILED, it
            for j in range(m):
                x[free[j]] = rhs[j]
        _matvec(ab, x, hx)
        same = True
        for i in range(n):
            y = x[i] - (g[i] + hx[i]) * dinv[i]
            if fixed[i]:
                new[i] = LOWER
            elif y < l[i] + (eps_l[i] if part[i] == LOWER else -eps_l[i]):
                new[i] = LOWER
            elif y > u[i] - (eps_u[i] if part[i] == UPPER else -eps_u[i]):
                new[i] = UPPER
            else:
                new[i] = FREE
            same = same and new[i] == part[i]
        if same:
            finite = True
            for i in range(n):
                finite = finite and math.isfinite(x[i])
                # np.clip's rule (np.maximum, then np.minimum), signed zeros and NaN included
                c = x[i] if (x[i] > l[i] or x[i] != x[i]) else l[i]
                x[i] = c if (c < u[i] or c != c) else u[i]
            return (CONVERGED if finite else NOT_FINITE), it
        part[:] = new
    return NOT_CONVERGED, max_iter
