"""The compiled eq. 8 kernel (numba, part of :mod:`.compiled`): the quantities of every
robot-primitive / obstacle-centre pair of a tick in one call, the reference being
:func:`.obstacle_pairs.pair_quantities` line for line (the same order of operations)."""

from __future__ import annotations

import math

import numba

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")


@_jit
def primitive_motion(S, qd, Jw, dJw, VA):
    """(v, ω) = J S_k q̇ and (a, α) = J̇ S_k q̇ at the world origin for every primitive k (its
    chain's joints only, q̈ = 0), into VA (P, 12): the same for every obstacle."""
    P, nv = S.shape
    for k in range(P):
        for i in range(6):
            sv = 0.0
            sa = 0.0
            for j in range(nv):
                u = S[k, j] * qd[j]
                sv += u * Jw[i, j]
                sa += u * dJw[i, j]
            VA[k, i] = sv
            VA[k, 6 + i] = sa


@_jit
def _pairs_of(c, dist, p, Jw, S, VA, radius, reach, normal, jac, vel, bias, active):
    """n = (p - c)/‖p - c‖, n^T J_p = ([n; p x n]^T J) ∘ S, n^T J_p q̇ and
    n^T J̇_p q̇ = [n; p x n]·(J̇ S q̇) + n·(ω x (v + ω x p)) per pair (eq. 8) of one obstacle,
    active where dist - radius < reach, into its buffers. False when the centre is on/inside a
    primitive (coal's normal is needed: the reference computes that obstacle)."""
    P, nv = S.shape
    for k in range(P):
        active[k] = dist[k] - radius < reach
        n0, n1, n2 = p[k, 0] - c[0], p[k, 1] - c[1], p[k, 2] - c[2]
        nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        if nn < 1e-9:
            return False
        n0, n1, n2 = n0 / nn, n1 / nn, n2 / nn
        p0, p1, p2 = p[k, 0], p[k, 1], p[k, 2]
        r = (n0, n1, n2, p1 * n2 - p2 * n1, p2 * n0 - p0 * n2, p0 * n1 - p1 * n0)
        normal[k, 0], normal[k, 1], normal[k, 2] = n0, n1, n2
        vl = 0.0
        b = 0.0
        for i in range(6):
            vl += r[i] * VA[k, i]
            b += r[i] * VA[k, 6 + i]
        for j in range(nv):
            s = 0.0
            for i in range(6):
                s += r[i] * Jw[i, j]
            jac[k, j] = s * S[k, j]
        w0, w1, w2 = VA[k, 3], VA[k, 4], VA[k, 5]
        vp0 = VA[k, 0] + (w1 * p2 - w2 * p1)
        vp1 = VA[k, 1] + (w2 * p0 - w0 * p2)
        vp2 = VA[k, 2] + (w0 * p1 - w1 * p0)
        b += n0 * (w1 * vp2 - w2 * vp1) + n1 * (w2 * vp0 - w0 * vp2) + n2 * (w0 * vp1 - w1 * vp0)
        vel[k] = vl
        bias[k] = b
    return True


@_jit
def obstacle_pairs(index, table, far, dist, p, Jw, dJw, S, qd, reach, normal, jac, vel, bias,
                   active, VA, ok):
    """The eq. 8 quantities of every pair of the obstacles ``index`` (rows of the stacked
    buffers (K, P, ...) and of ``table``, the ObstacleBatch table: centre in 0:3, radius in 9)
    in one call: the primitives' motion once (:func:`primitive_motion`), then each obstacle's
    pairs (:func:`_pairs_of`), except where ``far[k]`` (the broad phase: every pair beyond
    reach, all inactive; its normal, Jacobian, velocity and bias rows are left as they were,
    finite, and bind nothing: the QP's inactive rows have no finite bound); ``ok[i]`` False
    where obstacle index[i]'s centre is on a primitive; returns whether every ``ok`` is true."""
    primitive_motion(S, qd, Jw, dJw, VA)
    all_ok = True
    for i in range(index.shape[0]):
        k = index[i]
        if far[k]:
            active[k, :] = False
            ok[i] = True
            continue
        ok[i] = _pairs_of(table[k, 0:3], dist[k], p[k], Jw, S, VA, table[k, 9], reach,
                          normal[k], jac[k], vel[k], bias[k], active[k])
        all_ok = all_ok and ok[i]
    return all_ok
