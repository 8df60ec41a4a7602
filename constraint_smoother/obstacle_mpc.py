"""Smoothed obstacle positions by MPC (paper eq. 16-21), per axis or as a containing sphere.

Model (eq. 16), per axis: state [x, ẋ, ẍ], jerk input held over each T = 10 ms step. Its
trajectories are exactly the C² piecewise cubics with knots every T, i.e. uniform cubic B-splines
x̄(t) = Σ_i P_i B_i(t); the QP is written in their control points P_i (a change of basis of eq.
17-18, same model and same cost, far better conditioned than the jerk inputs: OSQP needs tens of
iterations instead of thousands at N = 150, see benchmarks/smoother_tick.py). With τ ∈ [0, T] in
segment j (control points P_j..P_{j+3}):

    x_j = (P_j + 4P_{j+1} + P_{j+2})/6,  ẋ_j = (P_{j+2} - P_j)/(2T),  ẍ_j = (P_j - 2P_{j+1} + P_{j+2})/T²,
    jerk u_j = (-P_j + 3P_{j+1} - 3P_{j+2} + P_{j+3})/T³

and the state now fixes P_0, P_1, P_2. Cost (eq. 19), or with the dynamic weights of eq. 21
(``dynamic=True``, eq. 20), normalised by α:

    min  Σ_{j=1..N} a_j (x_j - x^m_j)² + (β/α) Σ_{j=0..N-1} u_j²,   a_j = (max y - y_j + λ)/(max y - min y + λ)

with y = -s·x^m, s = the robot's side along the axis (a_j is largest where the obstacle is closest
to the robot; the paper's case s = -1 gives y = x^m).

Never less conservative at every instant: the consumer evaluates the cubic of segment j from the
published (x_j, ẋ_j, ẍ_j) and the jerk (ẍ_{j+1} - ẍ_j)/T (bounds.py), which is this B-spline
segment; a B-spline segment lies in the convex hull of its 4 control points, so bounding
P_j..P_{j+3} against the worst raw value holding anywhere in I_j = [t_j, t_{j+1}]
(:mod:`.sampling`, jumps between grid instants included) bounds the cubic at *every* instant of
I_j, a fortiori at the controller's 1 ms instants.

- ``per_axis`` (the paper's X ≤ x^m of eq. 19, with the side s_i ∈ {-1, +1} of the robot along
  axis i): s_i P_{i,k} ≥ s_i c_i for every raw c_i of the segments containing k. For a robot
  point p with s_i (p_i - x̄_i) ≥ 0 on every axis, |p_i - x̄_i| ≤ |p_i - c_i|: the smoothed sphere
  is at least as close as the real one -- conservative *only while the robot stays on those sides*.
- ``sphere`` (any geometry): a smoothed radius r̄ (first-order model, r̄(τ) linear on each segment)
  and per segment and axis e_{a,j} ≥ |P_{a,k} - c_a| for its 4 control points and every raw c
  holding in I_j, r̄_j ≥ r + Σ_a e_{a,j} and r̄_{j+1} ≥ r + Σ_a e_{a,j}. Then for τ in I_j,
  |c̄_a(τ) - c_a| ≤ e_{a,j} (convex function on the hull) and r̄(τ) ≥ min(r̄_j, r̄_{j+1}), so
  r̄(τ) ≥ r + ‖c̄(τ) - c(τ)‖₁ ≥ r + ‖c̄ - c‖₂: the smoothed sphere contains the real one.
  Cost adds (r̄_j - r)² + γ_r ṙ_j².

Bounds are tightened by ``margin`` [m] in the QP. The committed step is then made exact: the one
new fixed control point P_3 is clipped to its unmargined bound (per axis), or r̄_1 is raised to
cover P_0..P_3 exactly (sphere). A failed OSQP solve, or a state that violates the preview (an
unforeseen jump), gives the fallback: per axis the current position or, where it violates, the
worst raw position over I_0; for the sphere the current centre with the radius grown to contain
every raw centre of I_0; zero derivatives; the MPC re-initialised from it; the event reported.
"""

from __future__ import annotations

import numpy as np
import osqp
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .force_limit_mpc import CHECK_TOL, StepReport
from .sampling import grid_values, interval_values

FORMULATIONS = ("per_axis", "sphere")
_OK = {int(osqp.SolverStatus.OSQP_SOLVED)}


def dynamic_weights(xm: np.ndarray, side: np.ndarray, lam: float) -> np.ndarray:
    """Eq. 21 per axis: a_j = (max y - y_j + λ)/(max y - min y + λ), y = -side·x^m; (N, 3)."""
    y = -xm * side
    return (y.max(axis=0) - y + lam) / (y.max(axis=0) - y.min(axis=0) + lam)


def state_to_points(x, v, a, T):
    """Control points P_0, P_1, P_2 of the B-spline whose segment 0 starts at state (x, v, a)."""
    return np.array([x - v * T + a * T**2 / 3, x - a * T**2 / 6, x + v * T + a * T**2 / 3])


def points_to_states(P, T):
    """(x, v, a) at every knot j from control points P (n+2, ...): P_j, P_{j+1}, P_{j+2}."""
    x = (P[:-2] + 4 * P[1:-1] + P[2:]) / 6
    v = (P[2:] - P[:-2]) / (2 * T)
    a = (P[:-2] - 2 * P[1:-1] + P[2:]) / T**2
    return x, v, a


class ObstacleMpc:
    """The MPC of one obstacle: 3 axes (+ the radius for ``sphere``), one OSQP problem."""

    def __init__(self, radius: float, N: int, T: float, alpha: float, beta: float, sides, *,
                 dynamic: bool = False, lam: float = 0.01, formulation: str = "per_axis",
                 radius_rate_weight: float = 0.1, margin: float = 1e-6, eps: float = 1e-6,
                 max_iter: int = 4000):
        if formulation not in FORMULATIONS:
            raise ValueError(f"formulation must be one of {FORMULATIONS}")
        self.r, self.N, self.T = float(radius), int(N), float(T)
        if self.N < 4:
            raise ValueError("horizon N must be >= 4 steps")
        self.sides = np.asarray(sides, float).reshape(3)
        if not np.all(np.isin(self.sides, (-1.0, 1.0))):
            raise ValueError(f"sides must be -1 or +1 per axis, got {list(self.sides)}")
        self.dynamic, self.lam, self.formulation = bool(dynamic), float(lam), formulation
        self.margin, self.rho = float(margin), (beta / alpha) / T**6
        self.gr = radius_rate_weight / T**2
        self.sphere = formulation == "sphere"
        self._settings = dict(verbose=False, eps_abs=eps, eps_rel=eps, polishing=False,
                              warm_starting=True, max_iter=max_iter, adaptive_rho=True)
        self._build()
        self.reset()

    def reset(self) -> None:
        self.pos = self.vel = self.acc = None
        self.rbar = self.r
        self._solver = None
        self._w_prev = None

    # -- fixed structure ---------------------------------------------------------------------
    def _build(self):
        N = self.N
        n = N + 3
        Mx = sp.lil_matrix((N, n)); Mj = sp.lil_matrix((N, n))
        for j in range(1, N + 1):
            Mx[j - 1, j], Mx[j - 1, j + 1], Mx[j - 1, j + 2] = 1 / 6, 4 / 6, 1 / 6
        for j in range(N):
            Mj[j, j], Mj[j, j + 1], Mj[j, j + 2], Mj[j, j + 3] = -1.0, 3.0, -3.0, 1.0
        Mx, Mj = sp.csc_matrix(Mx), sp.csc_matrix(Mj)
        self._Fx, self._Ex = Mx[:, 3:], Mx[:, :3].toarray()
        self._Fj, self._Ej = Mj[:, 3:], Mj[:, :3].toarray()
        nP = 3 * N                                     # free control points, axis-major
        self.nP = nP
        nv = nP + (4 * N if self.sphere else 0)       # + r̄_1..r̄_N + e (3N)
        self.nv = nv
        # P = blkdiag_axes(Fxᵀ W_a Fx + ρ FjᵀFj) [+ radius block]; Px = M w + p_const
        blocks = [self._Fx.T @ self._Fx + self._Fj.T @ self._Fj for _ in range(3)]
        if self.sphere:
            D = sp.diags([np.ones(N), -np.ones(N - 1)], [0, -1], shape=(N, N), format="csc")
            Rr = sp.identity(N, format="csc") + self.gr * (D.T @ D)
            blocks += [Rr, sp.csc_matrix((3 * N, 3 * N))]
        pat = sp.triu(sp.block_diag(blocks, format="csc"), format="csc")
        pat.data[:] = 1.0
        pat.sort_indices()
        self._Ppat = pat
        pos = {}
        for c in range(pat.shape[1]):
            for k in range(pat.indptr[c], pat.indptr[c + 1]):
                pos[(pat.indices[k], c)] = k
        M = sp.lil_matrix((pat.nnz, 3 * N))
        pconst = np.zeros(pat.nnz)
        Fx, Fj = self._Fx.tocsr(), self._Fj.tocsr()
        for a in range(3):
            off = a * N
            for j in range(N):
                cols, vals = Fx.indices[Fx.indptr[j]:Fx.indptr[j + 1]], Fx.data[Fx.indptr[j]:Fx.indptr[j + 1]]
                for c1, v1 in zip(cols, vals):
                    for c2, v2 in zip(cols, vals):
                        if c1 <= c2:
                            M[pos[(off + c1, off + c2)], a * N + j] += v1 * v2
                cols, vals = Fj.indices[Fj.indptr[j]:Fj.indptr[j + 1]], Fj.data[Fj.indptr[j]:Fj.indptr[j + 1]]
                for c1, v1 in zip(cols, vals):
                    for c2, v2 in zip(cols, vals):
                        if c1 <= c2:
                            pconst[pos[(off + c1, off + c2)]] += self.rho * v1 * v2
        if self.sphere:
            Rt = sp.triu(Rr, format="coo")
            for i, c, v in zip(Rt.row, Rt.col, Rt.data):
                pconst[pos[(nP + i, nP + c)]] += v
        self._M, self._pconst = sp.csr_matrix(M), pconst
        # constraints
        if not self.sphere:
            self._A = sp.diags(np.repeat(self.sides, N), format="csc")
        else:
            rows, cols, vals = [], [], []
            r = 0
            self._erows = []      # (row, j, a, k, sign) for the bound computation
            for j in range(N):
                for a in range(3):
                    ecol = nP + N + a * N + j
                    for k in range(j, j + 4):          # control point index of segment j
                        for sg in (-1.0, 1.0):          # e + sg·P ≥ ...
                            rows.append(r); cols.append(ecol); vals.append(1.0)
                            if k >= 3:
                                rows.append(r); cols.append(a * N + k - 3); vals.append(sg)
                            self._erows.append((j, a, k, sg))
                            r += 1
            self._n_e = r
            self._rrows = []
            for j in range(N):
                for end in (j, j + 1):                 # r̄_end - Σ_a e_{a,j} ≥ r
                    if end >= 1:
                        rows.append(r); cols.append(nP + end - 1); vals.append(1.0)
                    for a in range(3):
                        rows.append(r); cols.append(nP + N + a * N + j); vals.append(-1.0)
                    self._rrows.append((j, end))
                    r += 1
            self._A = sp.csc_matrix((vals, (rows, cols)), shape=(r, nv))
            er = np.array(self._erows)
            self._e_j, self._e_a = er[:, 0].astype(int), er[:, 1].astype(int)
            self._e_k, self._e_s = er[:, 2].astype(int), er[:, 3]
            rr = np.array(self._rrows)
            self._r_j, self._r_end = rr[:, 0], rr[:, 1]
        self._A.sort_indices()

    # -- bounds from the preview ----------------------------------------------------------------
    def _worst(self, tabs, cents, t):
        if self.sphere:
            return (interval_values(tabs, cents, t, self.T, self.N, np.minimum),
                    interval_values(tabs, cents, t, self.T, self.N, np.maximum))
        return interval_values(tabs, cents * self.sides, t, self.T, self.N, np.maximum)  # s·c

    def _per_point(self, lo_seg):
        """Bound of control point k = worst over the segments j = k-3..k containing it; (N+3, 3)."""
        N = self.N
        pad = np.vstack([np.full((3, 3), -np.inf), lo_seg, np.full((3, 3), -np.inf)])
        out = np.full((N + 3, 3), -np.inf)
        for d in range(4):
            out = np.maximum(out, pad[3 - d:3 - d + N + 3])
        return out

    def _init(self, tabs, cents, t):
        k = max(np.searchsorted(tabs, t + 1e-9, side="right") - 1, 0)
        if self.sphere:
            self.pos = cents[k].copy()
            self.rbar = self.r + float(np.abs(cents - self.pos).sum(axis=1).max())
        else:
            self.pos = (cents * self.sides).max(axis=0) * self.sides    # most robot-side value
        self.vel, self.acc = np.zeros(3), np.zeros(3)

    def _fallback(self, tabs, cents, t):
        k0 = max(np.searchsorted(tabs, t - 1e-9, side="right") - 1, 0)
        k1 = max(np.searchsorted(tabs, t + self.T + 1e-9, side="right") - 1, 0)
        held = cents[k0:k1 + 1]                                       # raw centres of I_0
        if self.sphere:
            self.rbar = max(self.rbar, self.r + float(np.abs(held - self.pos).sum(axis=1).max()))
        else:
            worst = (held * self.sides).max(axis=0)
            sp_ = self.pos * self.sides
            self.pos = np.where(sp_ >= worst, sp_, worst) * self.sides
        self.vel, self.acc = np.zeros(3), np.zeros(3)

    # -- one tick ------------------------------------------------------------------------------
    def step(self, tabs: np.ndarray, cents: np.ndarray, t: float):
        """One MPC step at t; ``tabs`` (K,) absolute breakpoint times, ``cents`` (K, 3) centres.
        Returns (times, pos (P,3), vel, acc, radii (P,) or None, radius rates, StepReport)."""
        rep = StepReport()
        N, T = self.N, self.T
        if self.pos is None:
            self._init(tabs, cents, t)
            rep.status = "initialised"
        P0 = state_to_points(self.pos, self.vel, self.acc, T)           # (3 points, 3 axes)
        xm = grid_values(tabs, cents, t, T, N)[1:]                       # (N, 3) x^m_j
        w = dynamic_weights(xm, self.sides, self.lam) if self.dynamic else np.ones((N, 3))
        worst = self._worst(tabs, cents, t)
        ok, why, z = self._solve(P0, xm, w, worst)
        if ok:
            Pfree = z[:self.nP].reshape(3, N).T                          # (N, 3)
            Pall = np.vstack([P0, Pfree])                                # (N+3, 3)
            radii = rrates = None
            if self.sphere:
                rb = np.concatenate([[self.rbar], z[self.nP:self.nP + N]])
                lo_min, lo_max = worst
                seg = [0, 1]
                need = 0.0
                for a in range(3):     # exact cover of the fixed points P_0..P_3 (segments 0, 1)
                    dev = 0.0
                    for j in seg:
                        pts = Pall[j:j + 4, a] if j == 0 else Pall[1:4, a]
                        dev = max(dev, np.max(np.abs(pts - lo_min[j, a])),
                                  np.max(np.abs(pts - lo_max[j, a])))
                    need += dev
                rb[1] = max(rb[1], self.r + need)
                radii, rrates = rb, np.append(np.diff(rb) / T, 0.0)
            else:
                bound3 = self._per_point(worst)[3]                       # unmargined, s·P_3
                sP3 = Pall[3] * self.sides
                Pall[3] = np.maximum(sP3, bound3) * self.sides
            x, v, a = points_to_states(Pall, T)                          # (N+1, 3)
            rep.iterations = self._iters
        else:
            rep.status = f"fallback:{why}"
            rep.events.append(f"obstacle MPC {why} at t={t:.3f}: safe bound used")
            self._fallback(tabs, cents, t)
            self._solver = None                                          # re-initialise
            x = np.tile(self.pos, (N + 1, 1)); v = np.zeros((N + 1, 3)); a = np.zeros((N + 1, 3))
            radii = np.full(N + 1, self.rbar) if self.sphere else None
            rrates = np.zeros(N + 1) if self.sphere else None
        self.pos, self.vel, self.acc = x[1].copy(), v[1].copy(), a[1].copy()
        if self.sphere:
            self.rbar = float(radii[1])
        return T * np.arange(N + 1), x, v, a, radii, rrates, rep

    def _solve(self, P0, xm, w, worst):
        N, nP = self.N, self.nP
        # start check: the fixed points must already satisfy the bounds of segments 0..2
        if self.sphere:
            lo_min, lo_max = worst
            dev0 = sum(max(np.max(np.abs(P0[:, a] - lo_min[0, a])), np.max(np.abs(P0[:, a] - lo_max[0, a])))
                       for a in range(3))
            if self.rbar < self.r + dev0 - CHECK_TOL:
                return False, "start_violated", None
        else:
            bp = self._per_point(worst)                                  # (N+3, 3) s·P ≥
            if np.any(P0 * self.sides < bp[:3] - CHECK_TOL * (1 + np.abs(bp[:3]))):
                return False, "start_violated", None
        q_parts = []
        for ax in range(3):
            q_parts.append(self._Fx.T @ (w[:, ax] * (self._Ex @ P0[:, ax] - xm[:, ax]))
                           + self.rho * (self._Fj.T @ (self._Ej @ P0[:, ax])))
        q = np.concatenate(q_parts)
        inf = osqp.constant("OSQP_INFTY")
        if self.sphere:
            qr = np.zeros(N); qr -= self.r                               # (r̄ - r)²
            qr[0] -= self.gr * self.rbar                                 # γ(r̄_1 - r̄_0)²
            q = np.concatenate([q, qr, np.zeros(3 * N)])
            lo_min, lo_max = worst
            j, a, k, s = self._e_j, self._e_a, self._e_k, self._e_s
            # e + s·P ≥ s·c for every raw c: s = +1 → ≥ c_max, s = -1 → ≥ -c_min
            rhs = np.where(s > 0, lo_max[j, a], -lo_min[j, a])
            fixed = k < 3
            rhs = rhs - np.where(fixed, s * P0[np.minimum(k, 2), a], 0.0)
            lo_e = rhs + self.margin
            lo_r = np.full(len(self._r_j), self.r + self.margin)
            lo_r = np.where(self._r_end == 0, lo_r - self.rbar, lo_r)    # -Σe ≥ r - r̄_0
            l = np.concatenate([lo_e, lo_r])
            u = np.full_like(l, inf)
        else:
            bp = self._per_point(worst)[3:]                              # (N, 3) free points
            l = bp.T.ravel() + self.margin
            u = np.full_like(l, inf)
        l = np.where(np.isfinite(l), l, -inf)
        if not (np.all(np.isfinite(q)) and not np.any(np.isnan(l))):
            return False, "non_finite_input", None
        Px = self._M @ w.T.ravel() + self._pconst
        if self._solver is None:
            P = self._Ppat.copy(); P.data = Px
            self._solver = osqp.OSQP()
            self._solver.setup(P, q, self._A, l, u, **self._settings)
        elif self._w_prev is not None and np.array_equal(w, self._w_prev):
            self._solver.update(q=q, l=l, u=u)
        else:
            self._solver.update(q=q, l=l, u=u, Px=Px)
        self._w_prev = w.copy()
        # warm start: the exact unconstrained optimum (banded sparse solve) -- from it ADMM only
        # has to correct the active part; from the previous iterate the badly conditioned
        # (slow) directions of this smoothing problem would keep its error
        Pf = self._Ppat.copy(); Pf.data = Px
        Pf = Pf + sp.triu(Pf, 1).T + 1e-9 * sp.identity(self.nv)   # e has no cost: regularise
        z0 = spla.spsolve(Pf.tocsc(), -q)
        self._solver.warm_start(x=z0, y=np.zeros(self._A.shape[0]))
        res = self._solver.solve()
        self._iters = int(res.info.iter)
        if int(res.info.status_val) not in _OK or not np.all(np.isfinite(res.x)):
            return False, str(res.info.status), None
        return True, "solved", res.x
