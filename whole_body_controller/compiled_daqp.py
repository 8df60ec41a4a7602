"""The compiled DAQP kernels (numba, part of :mod:`.compiled`): DaqpSolver's checks, sense flags
and warm starts, and DAQP's C function ``daqp_quadprog`` called on the problem's rows that can
bind (qp_support.daqp_native, through its address: call_c), for the hard QP and the relaxed one;
the references are ``DaqpSolver.solve`` / ``_solve_relaxed`` through ``daqp.solve`` (the same x,
λ and iterations bit for bit: test/test_daqp_native.py)."""

from __future__ import annotations

import math

import numba
import numpy as np
from smooth_constraint_control.qp_support.daqp_native import (PROBLEM_M, RESULT_EXITFLAG,
                                                              RESULT_ITER, RESULT_SETUP_TIME,
                                                              RESULT_SOLVE_TIME, RESULT_VALUES)
from smooth_constraint_control.qp_support.native_call import call_c

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")
# daqp_native's pointers: function, result, problem, settings
FN, RES, PROB, SET = range(4)


@_jit
def daqp_compact(A, lu_clip, sense, A_c, lu_c, sense_c, rows_c, problem):
    """The rows with a finite (clipped) bound, in order, into DAQP's buffers (``A_c``, ``lu_c``,
    ``sense_c``; ``rows_c`` their rows in the problem) and their count into DAQP's problem
    struct (``problem``: its int32 words). A row bounded on neither side never binds, so DAQP
    gives the same x, λ and iterations without it, and its set-up costs O(rows n²): tens of
    obstacles leave most pair rows unbounded (eq. 8's rows beyond the activation distance)."""
    k = 0
    for i in range(lu_clip.shape[1]):
        lo, hi = lu_clip[0, i], lu_clip[1, i]
        if lo > -1e30 or hi < 1e30:
            for c in range(A.shape[1]):
                A_c[k, c] = A[i, c]
            lu_c[0, k] = lo
            lu_c[1, k] = hi
            sense_c[k] = sense[i]
            rows_c[k] = i
            k += 1
    problem[PROBLEM_M] = k


@_jit
def daqp_solve(native, words, problem, base, has_last, x, lam, last, sense_c, lam_c, rows_c):
    """DAQP on the compact buffers of :func:`daqp_compact` (``native``:
    daqp_native.NativeQP.pointers; its problem points to ``sense_c``), as DaqpSolver.solve: from
    the warm start, then (if there was one and it did not give an optimal finite x) once cold,
    with ``base`` (of the compact rows) copied into ``sense_c`` (each call: :func:`_call`). An
    optimal solution's λ goes to ``lam`` (zero on the rows DAQP was not given) and its active
    set to ``last``. Returns (True, solved, DAQP's exit flag,
    iterations, DAQP's own set-up + solve time over the attempts [s]) as :func:`build_qp`."""
    iters = 0
    flag = 0
    seconds = 0.0
    times = words.view(np.float64)
    k = problem[PROBLEM_M]
    for attempt in range(2 if has_last else 1):
        if attempt == 1:
            for j in range(k):
                sense_c[j] = base[rows_c[j]]
        flag = _call(native, words)
        iters += words[RESULT_ITER]
        seconds += times[RESULT_SOLVE_TIME] + times[RESULT_SETUP_TIME]
        if flag == 1 and _finite(x):
            _spread(lam_c, rows_c, k, lam, last)
            return True, True, flag, iters, seconds
    return True, False, flag, iters, seconds


@_jit
def daqp_relaxed(native, words, problem, k, base, soft, soft_last, has_soft_last, x, lam, lam_c,
                 sense_c, rows_c):
    """The relaxed QP (fallback 1) on the k compact rows of :func:`daqp_compact` (``native``:
    the pointers of a NativeQP over the same buffers with DAQP's soft settings), as
    DaqpSolver._solve_relaxed: the rows' sense = ``base`` on the equalities and the last relaxed
    active set ``soft_last`` elsewhere (warm, when there is one), then ``base`` (cold), each with
    the relaxable rows' SOFT flag (``soft``). Accepted: optimal or soft-optimal with a finite x;
    then λ goes to ``lam`` (zero on the other rows) and its active set to ``soft_last``.
    Returns (accepted, DAQP's exit flag, iterations)."""
    iters = 0
    flag = 0
    problem[PROBLEM_M] = k
    for attempt in range(2 if has_soft_last else 1):
        warm = attempt == 0 and has_soft_last
        for j in range(k):
            i = rows_c[j]
            b = base[i]
            sense_c[j] = (soft_last[i] if warm and b != 5 else b) | soft[i]
        flag = _call(native, words)
        iters += words[RESULT_ITER]
        if (flag == 1 or flag == 2) and _finite(x):
            _spread(lam_c, rows_c, k, lam, soft_last)
            return True, flag, iters
    return False, flag, iters


@_jit
def _call(native, words):
    """One call of DAQP's C function (``native``: NativeQP.pointers, ``words``: its result
    struct) with the result's values zeroed first (DAQP leaves them as they were when it stops
    early, and daqp.solve starts from a zeroed struct): DAQP's exit flag."""
    words[RESULT_VALUES:] = 0
    call_c(native[FN], (native[RES], native[PROB], native[SET]))
    return words[RESULT_EXITFLAG]


@_jit
def _spread(lam_c, rows_c, k, lam, last):
    """The λ of the k compact rows onto the problem's rows (0 on the others), and its active
    set into ``last``."""
    lam[:] = 0.0
    for j in range(k):
        lam[rows_c[j]] = lam_c[j]
    active_set(lam, last)


@_jit
def _finite(x):
    """Every entry finite (a finite sum of squares, else each one: a sum may overflow)."""
    total = 0.0
    for i in range(x.shape[0]):
        total += x[i] * x[i]
    if math.isfinite(total):
        return True
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
    return True


@_jit
def daqp_prepare(flat, lu, lu_clip, sense, base, last, has_last):
    """DaqpSolver's checks and inputs: False if P, q, A hold a NaN/inf or l ≤ u fails (a NaN
    bound); else the bounds clipped to ±1e30, base = EQUALITY (5) on the rows l = u, and
    sense = base on those rows and the last active set elsewhere (a warm start)."""
    total = 0.0
    for i in range(flat.shape[0]):
        total += flat[i]
    if not math.isfinite(total):
        return False
    m = lu.shape[1]
    for i in range(m):
        lo, hi = lu[0, i], lu[1, i]
        if math.isnan(lo) or math.isnan(hi):
            return False
        lo = min(max(lo, -1e30), 1e30)
        hi = min(max(hi, -1e30), 1e30)
        if not lo <= hi:
            return False
        lu_clip[0, i] = lo
        lu_clip[1, i] = hi
        base[i] = 5 if lo == hi else 0
        sense[i] = base[i] if (lo == hi or not has_last) else last[i]
    return True


@_jit
def active_set(lam, last):
    """The sense flags of the solution's active set (daqp_sense.active_set), into ``last``."""
    for i in range(lam.shape[0]):
        last[i] = 3 if lam[i] < 0 else (1 if lam[i] > 0 else 0)
