"""The QP of the per-axis obstacle MPC (paper eq. 19-20) in the control points of :mod:`.bspline`.

Variables: the free control points p = P_3..P_{N+2} of one axis (P_0..P_2 are the state now).
Cost (eq. 19, or eq. 20 with the weights a_j of eq. 21), divided by α:

    Σ_{j=1..N} a_j (x_j - x^m_j)² + ρ Σ_{j=0..N-1} (T³ u_j)²,   ρ = (β/α) / T⁶

subject to the bound s·p ≥ b (s = the robot's side, b from :mod:`.obstacle_mpc`: eq. 19's
X̂ ≤ x^m) and, optionally, the cap s·p ≤ c (no overshoot past the raw preview toward the robot;
:mod:`.obstacle_mpc` explains why).

Solvers (``solver``; ``benchmarks/smoother_tick.py`` measures them all):

- ``banded`` (the default): the condensed problem is a box QP whose Hessian has bandwidth 3, so
  :mod:`.banded_box_qp` solves it with banded Cholesky factorisations, O(N) each, warm-started
  with the previous partition shifted by one step; most ticks take 1-3 of them. When that method
  has not converged in ``BANDED_ITER`` iterations (a large change of the active set, e.g. a jump
  entering the preview), the same problem goes to DAQP (below), reduced to its variables with
  l < u and warm-started with the last partition. Both are exact (the optimum to rounding).
- ``daqp``: the condensed problem (H = Σ a FᵀF + ρ F_jᵀF_j, dense) with DAQP's
  dual active-set method, warm-started with the previous active set shifted by one step. It
  starts from the unconstrained optimum and adds the few active bounds (typically 0-5), so it
  is exact and takes a handful of iterations.
- ``osqp_sparse``: OSQP with the inputs as variables too (w_j = √ρ T³u_j) and the model
  (eq. 16: the jerk from four control points) as equality rows; block-diagonal Hessian.
- ``osqp_condensed``: OSQP on the condensed problem.

Why not OSQP: ρ ≈ 1e7 (α/β = 1e5, T = 10 ms) to 1e9 (α/β = 1e3). The problem's own conditioning
(cond(A H⁻¹ Aᵀ) on the active set, the same in every form) is ~1e9: ADMM needs thousands of
iterations whenever the active set changes, fails (``maximum iterations reached`` / ``solved
inaccurate``) on a large share of the ticks at α/β = 1e3, and in the condensed form its dual
residual is dominated by rounding (entries of ρ F_jᵀF_j cancel for a smooth plan), so "solved"
plans are centimetres to decimetres from the optimum. The numbers are in docs/smoother.md.
"""

from __future__ import annotations

import daqp
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from smooth_constraint_control.qp_support import fixed_order as fo
from smooth_constraint_control.qp_support import daqp_sense

from . import banded_box_qp as box
from .bspline import jerk_rows, position_rows
from .osqp_problem import INF, FixedQp, QpResult, QuadraticPattern

SOLVERS = ("banded", "daqp", "osqp_sparse", "osqp_condensed")
BANDED_ITER = 10   # banded active-set iterations before the DAQP fallback
MODELS = 4         # DAQP models kept per axis (one per set of fixed variables)
FEAS_TOL = 1e-12   # the unconstrained optimum on a bound up to rounding counts as feasible


def _shift(v: np.ndarray, blocks) -> np.ndarray:
    """Each block of v moved one step ahead, its last value repeated (receding horizon)."""
    out, i = [], 0
    for n in blocks:
        b = v[i:i + n]
        out.append(np.concatenate([b[1:], b[-1:]]) if n > 1 else b)
        i += n
    return np.concatenate(out)


class AxisModel:
    """The matrices of one axis: positions x = Ex P0 + Fx p, jerks T³u = Ej P0 + Fj p."""

    def __init__(self, N: int, rho: float):
        Fx, Fj = position_rows(N), jerk_rows(N)
        self.N, self.rho, self.sr = N, rho, np.sqrt(rho)
        self.Ex, self.Fx = Fx[:, :3].toarray(), sp.csr_matrix(Fx[:, 3:])
        self.Ej, self.Fj = Fj[:, :3].toarray(), sp.csr_matrix(Fj[:, 3:])
        self.FxT, self.FjT = self.Fx.T.tocsr(), self.Fj.T.tocsr()
        self.HJ = (rho * (self.FjT @ self.Fj)).toarray()
        self._HJ_band = box.band_of([np.diagonal(self.HJ, d).copy() for d in range(4)])
        self._band_map = self._tracking_band_map(Fx[:, 3:].toarray())

    @staticmethod
    def _tracking_band_map(F: np.ndarray) -> sp.csr_matrix:
        """The linear map a -> upper banded storage (4, N), flattened, of Fᵀ diag(a) F: its
        entry (d, i) (H[i, i + d], at ``ab[3 - d, i + d]``) is Σ_j a_j F[j, i] F[j, i + d]."""
        N = F.shape[1]
        rows, cols, vals = [], [], []
        for d in range(4):
            prod = F[:, :N - d] * F[:, d:]          # (j, i): F[j, i] F[j, i + d]
            j, i = np.nonzero(prod)
            rows.append((3 - d) * N + d + i)
            cols.append(j)
            vals.append(prod[j, i])
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(4 * N, F.shape[0]))

    def gradient(self, P0, xm, w):
        """(tracking part, jerk part) of the gradient at p = 0 (condensed form: their sum)."""
        return (self.FxT @ (w * (fo.matmul(self.Ex, P0) - xm)),
                self.rho * (self.FjT @ fo.matmul(self.Ej, P0)))

    def hessian(self, w) -> np.ndarray:
        """Dense H = Fxᵀ diag(a) Fx + ρ FjᵀFj of the condensed problem (from its band)."""
        return box.dense_of(self.band(w))

    def band(self, w) -> np.ndarray:
        """H in upper banded storage (4, N) (bandwidth 3: a jerk row spans 4 control points);
        the tracking part by one sparse product with the weights (``_tracking_band_map``)."""
        return self._HJ_band + (self._band_map @ w).reshape(4, self.N)

    def unconstrained(self, P0, xm, w) -> np.ndarray:
        """argmin of the cost without the bound (banded Cholesky): H p = -g."""
        H = self.hessian(w)
        ab = np.zeros((4, self.N))
        for d in range(4):
            ab[3 - d, d:] = np.diagonal(H, d)
        g1, g2 = self.gradient(P0, xm, w)
        return sla.solveh_banded(ab, -(g1 + g2), check_finite=False)

    def scaled_jerk(self, P0, p):
        return self.sr * (fo.matmul(self.Ej, P0) + self.Fj @ p)


class AxisQp:
    """Eq. 19/20 for one axis with the bound s·p ≥ b and the optional cap s·p ≤ c (per free
    control point)."""

    def __init__(self, N: int, rho: float, side: float, solver: str = "banded", *,
                 eps: float = 1e-4, max_iter: int = 4000):
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
        self.N, self.side, self.solver = int(N), float(side), solver
        self.model = m = AxisModel(self.N, rho)
        N = self.N
        if solver == "osqp_sparse":
            pat = QuadraticPattern(2 * N)
            pat.add(m.Fx, 0, "w")
            pat.add(sp.identity(N), N)
            A = sp.vstack([sp.hstack([-m.sr * m.Fj, sp.identity(N)]),
                           sp.hstack([self.side * sp.identity(N), sp.csr_matrix((N, N))])])
            self._blocks = [N, N]
        elif solver == "osqp_condensed":
            pat = QuadraticPattern(N)
            pat.add(m.Fx, 0, "w")
            pat.add(m.Fj, 0, None, scale=rho)
            A = self.side * sp.identity(N)
            self._blocks = [N]
        if solver not in ("daqp", "banded"):
            pat.build()
            self.qp = FixedQp(pat, A, eps=eps, max_iter=max_iter)
        self._H = self._H_w = self._band = self._band_w = None
        self._models: dict[bytes, daqp.Model] = {}   # _reduced_model's, by the fixed variables
        self._last = None
        self.fallbacks = 0          # banded: solves that went to DAQP

    def reset(self) -> None:
        self._last = None

    def solve(self, P0: np.ndarray, xm: np.ndarray, w: np.ndarray, b: np.ndarray,
              cap: np.ndarray | None = None, *, multipliers: bool = True) -> QpResult:
        """Free control points p (``x`` of the result) for fixed P0 (3,), references x^m (N,),
        weights a (N,), lower bounds b (N,) on s·p and upper bounds ``cap`` (N,, ≥ b) on s·p
        (none when ``None``). ``multipliers=False``: the banded solver leaves the result's ``y``
        None (the bound's multipliers -(g + H p): two banded products the MPC does not use)."""
        if cap is None:
            cap = np.full(self.N, INF)
        if self.solver == "banded":
            return self._solve_banded(P0, xm, w, b, cap, multipliers)
        if self.solver == "daqp":
            return self._solve_daqp(P0, xm, w, b, cap)
        return self._solve_osqp(P0, xm, w, b, cap)

    def _solve_daqp(self, P0, xm, w, b, cap) -> QpResult:
        m, N, s = self.model, self.N, self.side
        if self._H is None or not np.array_equal(w, self._H_w):
            self._H, self._H_w = m.hessian(w), w.copy()
        g1, g2 = m.gradient(P0, xm, w)
        big = 1e30                              # daqp's "no bound"
        lo, hi = np.asarray(b, float), np.minimum(cap, big)
        bl, bu = (lo, hi) if s > 0 else (-hi, -lo)
        sense = np.zeros(N, dtype=np.intc)
        if self._last is not None:
            sense[:] = _shift(self._last, [N])
        x, _f, flag, info = daqp.solve(self._H, g1 + g2, np.zeros((0, N)), bu, bl, sense)
        it = int(info["iterations"])
        if flag != daqp_sense.OPTIMAL or not np.all(np.isfinite(x)):
            self._last = None
            return QpResult(False, f"daqp exit flag {flag}", None, None, it)
        lam = np.asarray(info["lam"])
        self._last = daqp_sense.active_set(lam)
        return QpResult(True, "solved", np.asarray(x, float), lam, it)

    def _solve_banded(self, P0, xm, w, b, cap, multipliers: bool = True) -> QpResult:
        m, N, s = self.model, self.N, self.side
        if self._band is None or not np.array_equal(w, self._band_w):
            self._band, self._band_w = m.band(w), w.copy()
        g1, g2 = m.gradient(P0, xm, w)
        g = g1 + g2
        lo, hi = np.asarray(b, float), np.asarray(cap, float)
        l, u = (lo, hi) if s > 0 else (-hi, -lo)
        warm = None if self._last is None else _shift(self._last, [N]).astype(np.int8)
        res = box.solve_box_qp(self._band, g, l, u, warm, max_iter=BANDED_ITER)
        if res.ok:
            self._last = res.partition
            return QpResult(True, "solved", res.x, self._multipliers(g, res.x, multipliers),
                            res.iterations)
        self.fallbacks += 1
        return self._solve_reduced_daqp(g, l, u, warm, res.iterations, multipliers)

    def _multipliers(self, g, x, wanted: bool):
        """The bound's multipliers -(g + H x) of the banded solve's H, or None if not wanted."""
        return -(g + box.band_matvec(self._band, x)) if wanted else None

    def _solve_reduced_daqp(self, g, l, u, warm, it0, multipliers: bool = True) -> QpResult:
        """DAQP on the variables with l < u (the others are fixed at l = u), warm-started with
        the partition ``warm``, in a ``daqp.Model`` set up once per Hessian and set of free
        variables (:meth:`_reduced_model`)."""
        N = self.N
        fixed = l == u
        keep = np.flatnonzero(~fixed)
        x = np.where(fixed, l, 0.0)
        part = np.full(N, box.LOWER, dtype=np.int8)
        it = it0
        if keep.size:
            H = self._reduced_hessian()
            gr = g[keep] + fo.matmul(H[np.ix_(keep, np.flatnonzero(fixed))], l[fixed])
            sense = np.zeros(keep.size, dtype=np.intc)
            if warm is not None:
                wk = warm[keep]
                sense[wk == box.LOWER] = daqp_sense.ACTIVE | daqp_sense.LOWER
                sense[wk == box.UPPER] = daqp_sense.ACTIVE
            big = 1e30
            flag, xr, info = self._reduced_model(H, keep, fixed, gr, np.minimum(u[keep], big),
                                                 np.maximum(l[keep], -big), sense)
            it += int(info["iterations"])
            if flag != daqp_sense.OPTIMAL or not np.all(np.isfinite(xr)):
                self._last = None
                return QpResult(False, f"daqp exit flag {flag}", None, None, it)
            lam = np.asarray(info["lam"])
            x[keep] = np.clip(xr, l[keep], u[keep])
            part[keep] = np.where(lam < 0, box.LOWER, np.where(lam > 0, box.UPPER, box.FREE))
        self._last = part
        return QpResult(True, "solved", x, self._multipliers(g, x, multipliers), it)

    def _reduced_hessian(self) -> np.ndarray:
        """The dense H of the banded solve's weights (recomputed, and the models of
        :meth:`_reduced_model` dropped, when the weights changed)."""
        if self._H is None or not np.array_equal(self._band_w, self._H_w):
            self._H, self._H_w = self.model.hessian(self._band_w), self._band_w.copy()
            self._models.clear()
        return self._H

    def _reduced_model(self, H, keep, fixed, f, bu, bl, sense):
        """(exit flag, x, info) of DAQP on H[keep, keep]: a ``daqp.Model`` per set of free
        variables (the last ``MODELS``), set up once -- DAQP's set-up factorises the dense
        Hessian, ≈ 0.72 ms of a cold ``daqp.solve``'s 0.77 ms at N = 150 -- then only updated
        (f, bounds, warm start): the same iterations and x to rounding as ``daqp.solve``."""
        key = fixed.tobytes()
        model = self._models.pop(key, None)
        if model is None:
            model = daqp.Model()
            flag, _ = model.setup(H[np.ix_(keep, keep)], f, np.zeros((0, keep.size)), bu, bl, sense)
        else:
            flag = model.update(f=f, bupper=bu, blower=bl, sense=sense)
        if flag < 0:
            return flag, None, {"iterations": 0}
        self._models[key] = model                      # the most recently used last
        while len(self._models) > MODELS:
            self._models.pop(next(iter(self._models)))
        x, _f, flag, info = model.solve()
        if flag != daqp_sense.OPTIMAL:
            self._models.pop(key)                      # set up afresh next time
        return flag, x, info

    def _solve_osqp(self, P0, xm, w, b, cap) -> QpResult:
        m, N, s = self.model, self.N, self.side
        g1, g2 = m.gradient(P0, xm, w)
        pu = m.unconstrained(P0, xm, w)
        feasible = bool(np.all(s * pu >= b - FEAS_TOL * (1 + np.abs(b)))
                        and np.all(s * pu <= cap + FEAS_TOL * (1 + np.abs(b))))
        sparse = self.solver == "osqp_sparse"
        if sparse:
            beq = m.sr * fo.matmul(m.Ej, P0)
            q = np.concatenate([g1, np.zeros(N)])
            l = np.concatenate([beq, b])
            u = np.concatenate([beq, cap])
        else:
            q, l, u = g1 + g2, b, cap
        if feasible or self._last is None:
            pc = pu if feasible else np.clip(s * pu, b, cap) * s
            xu = np.concatenate([pc, m.scaled_jerk(P0, pc)]) if sparse else pc
            y = np.zeros(self.qp.m)
            if sparse:
                y[:N] = -xu[N:]          # KKT of the w block: w + y = 0
            warm = (xu, y)
        else:
            warm = (_shift(self._last[0], self._blocks), _shift(self._last[1], self._blocks))
        res = self.qp.solve(q, l, u, {"w": w}, warm)
        self._last = (res.x, res.y) if res.ok else None
        if res.ok:
            res.x = res.x[:N]
        return res
