"""The compiled hot path of the tick (numba, optional): the arithmetic of the reference pieces
written as loops over preallocated buffers, so a tick calls four small kernels instead of ~150
NumPy functions (each ~1 µs of Python overhead on a 7-joint arm: `make bench`'s profile of one
tick, docs/bench.md).

Each kernel mirrors one reference implementation line for line, in the same order of operations
(the sums of the small matrix products are sequential here where NumPy calls BLAS, so the
results agree to ~1e-15 relative, not bit for bit; test/test_controller_compiled.py checks the
torques of the closed loop to 1e-9 N m):

- ``obstacle_pairs`` (:mod:`.compiled_pairs`): the eq. 8 quantities of every robot primitive
  for every obstacle of the tick in one call (``RobotState._update_distances_primitives``);
- :func:`build_qp`: every task's cost term (eq. 10) and every constraint's per-tick rows
  (eq. 2, 4-6, 8, 9/12, rigid contact) into the QPProblem's buffers (the pieces' ``add`` /
  ``write``), called as :func:`build_qp_bound` on its arrays bound once (:class:`BuildArgs`);
- the DAQP kernels (:mod:`.compiled_daqp`): :func:`daqp_prepare` / :func:`active_set`, the checks,
  clipped bounds and DAQP sense flags around ``daqp.solve`` (``DaqpSolver.solve``);
  :func:`daqp_compact` / :func:`daqp_solve` / :func:`daqp_relaxed`: DAQP's C ``daqp_quadprog`` on
  the rows of those buffers that can bind, warm then cold as ``DaqpSolver.solve`` and
  ``_solve_relaxed`` (qp_support.daqp_native), called through its address (call_c).

Numba is imported here only; :mod:`.compiled_build` loads this module when numba is installed.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba.core import types
from numba.experimental import structref
from smooth_constraint_control.qp_support.native_call import call_c

from . import compiled_daqp, compiled_pairs

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")
#: the eq. 8 kernel and the DAQP kernels, kernels of this module (load_kernels)
obstacle_pairs = compiled_pairs.obstacle_pairs
daqp_prepare, daqp_compact, daqp_solve = (compiled_daqp.daqp_prepare, compiled_daqp.daqp_compact,
                                          compiled_daqp.daqp_solve)
daqp_relaxed, active_set, _finite = (compiled_daqp.daqp_relaxed, compiled_daqp.active_set,
                                     compiled_daqp._finite)

# par: the pieces' live scalars (CompiledBuild.configure)
KP_POS, KD_POS, KP_ROT, KD_ROT, MAX_ERR, POST_KP, POST_KD, POST_W, JERK_W, FORCE_W, F_REF, \
    QLIM_DT, VLIM_DT, OBS_DT, D_SAFE, AMPLITUDE, FREQUENCY, N_PAR = range(18)
# lay: dimensions, row offsets, the offsets of CompiledBuild's workspace (CompiledBuild.__init__)
NV, NC, NX, NROWS, R_EOM, R_RIGID, R_POS, R_VEL, R_OBS, R_FB, R_CB, NPAIR, NOBS, NCB, TASK_FRAME, \
    IN_CONTACT, ON0, ON1, ON2, W_PAR, W_VEC, W_NORMALS, W_BASES, W_LIMITS, W_OBS, W_PRESENT, \
    W_ERR, W_DMIN, W_DSIG, W_SCR, W_END, DAQP, ROTATION_ERROR, CONTACT_FRAMES = range(34)
# lay[DAQP]: what build_qp does for the solver after the rows
NO_SOLVER, DAQP_PREPARE, DAQP_SOLVE = 0, 1, 2
FN = compiled_daqp.FN       # (native[FN]: DAQP's C function, 0 when unbound)


@_jit
def _frame_task(P, f, J, v, a, W, pos, e_rot, ref, par, err, WE, cmd):
    """FrameTask.add (§II.A): a^cmd = a^ref + K_p sat(e) + K_d (v^ref - v) - J̇q̇,
    P_qdd += J^T W J, f_qdd -= (W J)^T a^cmd; ``err`` = the unsaturated e."""
    nv = J.shape[1]
    for i in range(3):
        err[i] = ref[0, i] - pos[i]
        err[3 + i] = e_rot[i]
    kp_pos, kd_pos, kp_rot, kd_rot, emax = (par[KP_POS], par[KD_POS], par[KP_ROT], par[KD_ROT],
                                            par[MAX_ERR])
    for i in range(6):
        cmd[i] = (ref[2, i] if i < 3 else 0.0) + (kp_pos if i < 3 else kp_rot) * err[i]
    if emax > 0.0:
        n = math.sqrt(err[0] * err[0] + err[1] * err[1] + err[2] * err[2])
        if n > emax:
            s = kp_pos * (1.0 - emax / n)
            for i in range(3):
                cmd[i] -= s * err[i]
    for i in range(6):
        cmd[i] += ((ref[1, i] if i < 3 else 0.0) - v[i]) * (kd_pos if i < 3 else kd_rot)
        cmd[i] -= a[i]
    for i in range(6):
        for j in range(nv):
            s = 0.0
            for k in range(6):
                s += W[i, k] * J[k, j]
            WE[i, j] = s
    for r in range(nv):
        for c in range(nv):
            s = 0.0
            for i in range(6):
                s += J[i, r] * WE[i, c]
            P[r, c] += s
        s = 0.0
        for i in range(6):
            s += WE[i, r] * cmd[i]
        f[r] -= s


@_jit
def _diagonal_tasks(P, f, q, qd, qdd_prev, vec, normals, par, lay, has_prev):
    """PostureTask, ContactForceTask, MinJerkTask and Regularization (eq. 10), in that order."""
    nv, nx = lay[NV], lay[NX]
    w = par[POST_W]
    if w > 0.0:
        for j in range(nv):
            cmd = par[POST_KP] * (vec[j] - q[j]) - par[POST_KD] * qd[j]
            P[j, j] += w
            f[j] -= w * cmd
    w = par[FORCE_W]
    if lay[IN_CONTACT] and w > 0.0:
        wf = w * par[F_REF]
        for i in range(lay[NC]):
            for k in range(3):
                c = 2 * nv + 3 * i + k
                P[c, c] += w
                f[c] -= wf * normals[i, k]
    w = par[JERK_W]
    if w > 0.0 and has_prev:
        for j in range(nv):
            P[j, j] += w
            f[j] -= w * qdd_prev[j]
    reg = 5 * nv
    for j in range(nx):
        P[j, j] += vec[reg + j]


@_jit
def _dynamics_rows(A, l, u, q, qd, M, h, Jf, Af, vec, bases, lay, par):
    """EquationOfMotion (eq. 2), RigidContact, JointPositionLimit (eq. 5), JointVelocityLimit
    (eq. 4): the entries that change per tick."""
    nv, nc = lay[NV], lay[NC]
    r0 = lay[R_EOM]
    for i in range(nv):
        for c in range(nv):
            A[r0 + i, c] = M[i, c]
        for k in range(nc):
            J = Jf[lay[CONTACT_FRAMES + k]]
            for j in range(3):
                A[r0 + i, 2 * nv + 3 * k + j] = -J[j, i]
        l[r0 + i] = -h[i]
        u[r0 + i] = l[r0 + i]
    if lay[IN_CONTACT] and (lay[ON0] or lay[ON1] or lay[ON2]):
        for k in range(nc):
            J, a, B = Jf[lay[CONTACT_FRAMES + k]], Af[lay[CONTACT_FRAMES + k]], bases[k]
            for r in range(3):
                row = lay[R_RIGID] + 6 * k + r
                for c in range(nv):
                    A[row, c] = B[r, 0] * J[0, c] + B[r, 1] * J[1, c] + B[r, 2] * J[2, c]
                if lay[ON0 + r]:
                    rhs = -B[r, 0] * a[0] + -B[r, 1] * a[1] + -B[r, 2] * a[2]
                    l[row] = rhs
                    u[row] = rhs
    dt = par[QLIM_DT]
    kk = 2.0 / (dt * dt)
    dv = par[VLIM_DT]
    for j in range(nv):
        pred = qd[j] * dt + q[j]
        l[lay[R_POS] + j] = (vec[nv + j] - pred) * kk
        u[lay[R_POS] + j] = (vec[2 * nv + j] - pred) * kk
        l[lay[R_VEL] + j] = (vec[4 * nv + j] - qd[j]) / dv
        u[lay[R_VEL] + j] = (vec[3 * nv + j] - qd[j]) / dv


@_jit
def _obstacle_rows(A, l, obs, present, dist, normal, jac, vel, bias, active, lay, par, dmin,
                   dsig):
    """ObstacleAvoidance (eq. 8 divided by δt_c²/2): A = n^T J_p, l = (d_safe - d - ḋ δt_c)
    (2/δt_c²) - (n^T J̇_p q̇ - n^T c̈) on the active pairs, -inf elsewhere; dsig = d per pair,
    dmin = its minimum."""
    nv, P = lay[NV], lay[NPAIR]
    dt = par[OBS_DT]
    k2 = 2.0 / (dt * dt)
    for o in range(lay[NOBS]):
        r0 = lay[R_OBS] + o * P
        if not present[o]:
            for p in range(P):
                for c in range(nv):
                    A[r0 + p, c] = 0.0
                l[r0 + p] = -np.inf
            continue
        m = np.inf
        for p in range(P):
            n = normal[o, p]
            d = dist[o, p] - obs[o, 9]
            dsig[o, p] = d
            m = min(m, d)
            nc = n[0] * obs[o, 3] + n[1] * obs[o, 4] + n[2] * obs[o, 5]
            na = n[0] * obs[o, 6] + n[1] * obs[o, 7] + n[2] * obs[o, 8]
            d_dot = vel[o, p] - nc - obs[o, 10]
            for c in range(nv):
                A[r0 + p, c] = jac[o, p, c]
            lo = (par[D_SAFE] - d - d_dot * dt) * k2 - (bias[o, p] - na)
            l[r0 + p] = lo if active[o, p] else -np.inf
        dmin[o] = m


@_jit
def _force_rows(l, u, limits, lay):
    """ContactForceBound (eq. 9/12: 0 ≤ f_n ≤ f̄) and CoupledForceBound (Σ C f ≤ f̄)."""
    inc = lay[IN_CONTACT]
    for i in range(lay[NC]):
        r = lay[R_FB] + i
        l[r] = 0.0 if inc else -np.inf
        u[r] = max(limits[i], 0.0) if inc else np.inf
    for i in range(lay[NCB]):
        u[lay[R_CB] + i] = limits[lay[NC] + i] if inc else np.inf


@_jit
def build_qp(lay, ws, t, q, qd, M, h, Jf, Vf, Af, Rpos, Rf, R_ref, W, e_rot, qdd_prev, has_prev,
             dist, normal, jac, vel, bias, active, flat, lu, lu_clip, sense, base, last, has_last,
             native, words, problem, x, lam, A_c, lu_c, sense_c, lam_c, rows_c):
    """The QP of eq. 10 for this tick into the problem's buffers (``flat`` = [P, q, A], ``lu`` =
    [l; u]): the cost (zeroed, then the tasks) and the rows; then for DAQP (lay[DAQP]) its
    inputs (:func:`daqp_prepare`) and, with DAQP_SOLVE, the solve (:func:`daqp_solve`) of the
    rows that can bind (:func:`daqp_compact`). The
    orientation error ``e_rot`` = log3(R_ref R_f^T) is given, or written here by Pinocchio's
    log3 when lay[ROTATION_ERROR] holds the address of native_update's C function.
    Returns (data finite, solved: optimal with a finite x, DAQP's exit flag, iterations, DAQP's
    time [s]); flag 0 (no DAQP exit flag is 0): not solved here."""
    nv, nc, nx, m = lay[NV], lay[NC], lay[NX], lay[NROWS]
    P, f = flat[:nx * nx].reshape(nx, nx), flat[nx * nx:nx * nx + nx]
    A, l, u = flat[nx * nx + nx:].reshape(m, nx), lu[0], lu[1]
    par, vec = ws[lay[W_PAR]:lay[W_VEC]], ws[lay[W_VEC]:lay[W_NORMALS]]
    normals = ws[lay[W_NORMALS]:lay[W_BASES]].reshape(nc, 3)
    bases = ws[lay[W_BASES]:lay[W_LIMITS]].reshape(nc, 3, 3)
    limits, obs = ws[lay[W_LIMITS]:lay[W_OBS]], ws[lay[W_OBS]:lay[W_PRESENT]].reshape(-1, 11)
    present, err, dmin = ws[lay[W_PRESENT]:lay[W_ERR]], ws[lay[W_ERR]:lay[W_DMIN]], \
        ws[lay[W_DMIN]:lay[W_DSIG]]
    dsig, scr = ws[lay[W_DSIG]:lay[W_SCR]].reshape(-1, lay[NPAIR]), ws[lay[W_SCR]:lay[W_END]]
    P[:, :] = 0.0
    f[:] = 0.0
    ref = scr[:9].reshape(3, 3)     # position, velocity, acceleration of the frame reference
    ref[:, :] = 0.0
    cmd, WE = scr[9:15], scr[15:15 + 6 * nv].reshape(6, nv)
    cen, ax = vec[5 * nv + nx:], vec[5 * nv + nx + 3:]
    if lay[IN_CONTACT]:
        for i in range(3):
            ref[0, i] = cen[i]
    else:
        amp, w = par[AMPLITUDE], 2.0 * np.pi * par[FREQUENCY]
        s, c = math.sin(w * t), math.cos(w * t)
        for i in range(3):
            ref[0, i] = cen[i] + amp * s * ax[i]
            ref[1, i] = amp * w * c * ax[i]
            ref[2, i] = -amp * w * w * s * ax[i]
    tf = lay[TASK_FRAME]
    if lay[ROTATION_ERROR] != 0:
        call_c(lay[ROTATION_ERROR], (R_ref.ctypes.data, Rf[tf].ctypes.data, e_rot.ctypes.data))
    _frame_task(P, f, Jf[tf], Vf[tf], Af[tf], W, Rpos[tf], e_rot, ref, par, err, WE, cmd)
    _diagonal_tasks(P, f, q, qd, qdd_prev, vec, normals, par, lay, has_prev)
    _dynamics_rows(A, l, u, q, qd, M, h, Jf, Af, vec, bases, lay, par)
    _obstacle_rows(A, l, obs, present, dist, normal, jac, vel, bias, active, lay, par, dmin, dsig)
    _force_rows(l, u, limits, lay)
    if lay[DAQP] == NO_SOLVER:
        return True, False, 0, 0, 0.0
    if not daqp_prepare(flat, lu, lu_clip, sense, base, last, has_last):
        return False, False, 0, 0, 0.0
    if lay[DAQP] == DAQP_SOLVE and native[FN] != 0:     # (never a call of address 0)
        daqp_compact(A, lu_clip, sense, A_c, lu_c, sense_c, rows_c, problem)
        return daqp_solve(native, words, problem, base, has_last, x, lam, last, sense_c, lam_c,
                          rows_c)
    return True, False, 0, 0, 0.0


@structref.register
class BuildArgsType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class BuildArgs(structref.StructRefProxy):
    """:func:`build_qp`'s 31 arrays in one object: :func:`build_qp_bound` takes one argument (numba's
    dispatch costs ≈ 0.08 µs per array argument: ≈ 2.4 µs of the tick, controller_tick.py)."""


structref.define_proxy(BuildArgs, BuildArgsType, [
    "lay", "ws", "q", "qd", "M", "h", "Jf", "Vf", "Af", "Rpos", "Rf", "R_ref", "W", "e_rot",
    "qdd_prev", "dist", "normal", "jac", "vel", "bias", "active", "flat", "lu", "lu_clip",
    "sense", "base", "last", "native", "words", "problem", "x", "lam", "A_c", "lu_c", "sense_c",
    "lam_c", "rows_c"])


@_jit
def build_qp_bound(a, t, has_prev, has_last):
    """:func:`build_qp` on the arrays of ``a`` (a :class:`BuildArgs`) and this tick's scalars."""
    return build_qp(a.lay, a.ws, t, a.q, a.qd, a.M, a.h, a.Jf, a.Vf, a.Af, a.Rpos, a.Rf, a.R_ref,
                    a.W, a.e_rot, a.qdd_prev, has_prev, a.dist, a.normal, a.jac, a.vel, a.bias,
                    a.active, a.flat, a.lu, a.lu_clip, a.sense, a.base, a.last, has_last,
                    a.native, a.words, a.problem, a.x, a.lam, a.A_c, a.lu_c, a.sense_c, a.lam_c,
                    a.rows_c)
