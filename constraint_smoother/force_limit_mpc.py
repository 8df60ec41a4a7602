"""Smoothed force limits f̄ by MPC (paper eq. 12-14), several bounds and their couplings in one QP.

Model (eq. 13), per bound i, with the input u_j = ḟ_j T (scaled to newtons):

    f̄_{j+1} = f̄_j + ḟ_j T

Problem (eq. 14), over the grid t_j = t + jT, j = 0..N:

    min  Σ_{j=1..N} ‖f̄_j - f_max(t_j)‖² + γ Σ_{j=0..N-1} ‖ḟ_j‖²
    s.t. 0 ≤ f̄(τ) ≤ f_max(τ)  for every τ in I_j = [t_j, t_{j+1}]        (eq. 14c, see below)
         C f̄(τ) ≤ 0          (couplings, the paper's f̄1 + f̄2 ≤ f3 as the row [1, 1, -1])

Never less conservative at every instant: the consumer evaluates f̄(τ) = f̄_j + ḟ_j (τ - t_j)
(bounds.py), a straight segment, so f̄ on I_j lies between its end values. Both ends of every
interval are constrained against the worst raw value holding anywhere in I_j (the minimum over
the interval, jumps between grid instants included, :mod:`.sampling`), and couplings at both ends
(a linear function of a segment is extreme at its ends): the bound then holds at every instant of
I_j, not only at the samples. The QP uses the bounds themselves (``margin`` > 0 tightens them);
after each solve the committed step f̄_1 is recomputed from the first input, projected into its
rows (it is within OSQP's tolerance of them) and checked exactly (tolerance 1e-9 N). A failed
check, an OSQP status other than ``solved`` or a state that already violates the preview (a drop
with no warning) gives the *fallback*: f̄ = min(f̄, worst raw value over I_0), clipped at 0, rate 0 (and f̄ = 0 for
the bounds of a violated coupling row), the MPC state re-initialised to it, and the event reported.

Solvers (``form``): without coupling rows the problem in the states f̄_1..f̄_N is a box QP
(each state between 0 and the smaller upper bound of the two intervals it ends and starts) with
the tridiagonal Hessian I + (γ/T²) DᵀD per bound (D: first differences), an M-matrix, so the
primal-dual active set method of :mod:`.banded_box_qp` solves it exactly with tridiagonal
Cholesky factorisations (``banded``, the default); with couplings, or ``sparse`` / ``condensed``,
the OSQP forms of :mod:`.linear_mpc`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from smooth_constraint_control.qp_support import fixed_order as fo
from smooth_constraint_control.contract.bounds import ForceLimitPreview, SmoothedForceLimits

from .solvers import banded_box_qp as box
from .solvers.linear_mpc import LinearMpc, MpcSolution
from .sampling import grid_values, interval_values

CHECK_TOL = 1e-9


@dataclass
class StepReport:
    """What happened in one MPC step (the node logs it; tests read it)."""

    status: str = "solved"             # solved | initialised | fallback:<why> | none
    events: list = field(default_factory=list)
    iterations: int = 0


class ForceLimitMpc:
    """MPC of eq. 13-14 for the bounds ``ids`` (the preview may list them in any order)."""

    def __init__(self, ids, N: int, T: float, gamma: float, coupling=None, *,
                 form: str = "banded", margin: float = 0.0):
        self.ids = tuple(ids)
        n = len(self.ids)
        self.N, self.T, self.gamma, self.margin = int(N), float(T), float(gamma), float(margin)
        C = np.zeros((0, n)) if coupling is None else np.atleast_2d(np.asarray(coupling, float))
        C = C[np.any(C != 0, axis=1)] if C.size else np.zeros((0, n))
        if C.shape[1] != n:
            raise ValueError(f"coupling matrix has {C.shape[1]} columns for {n} bounds")
        self.coupling = C
        I = np.eye(n)
        # interval rows: [f̄_j; f̄_{j+1}; C f̄_j; C f̄_{j+1}]
        H = np.vstack([I, I, C, C])
        G = np.vstack([np.zeros((n, n)), I, np.zeros_like(C), C])
        self.banded = form == "banded" and C.shape[0] == 0
        self.mpc = LinearMpc(I, I, I, np.full(n, gamma / T**2), H, G, self.N,
                             "sparse" if form == "banded" else form)
        if self.banded:
            self._band = self._tridiagonal(n)
        self.state: np.ndarray | None = None
        self._partition = None

    def reset(self) -> None:
        self.state = None
        self._partition = None

    # -- the banded form (no couplings) ------------------------------------------------------
    def _tridiagonal(self, n: int) -> np.ndarray:
        """Banded storage of the Hessian of eq. 14 in the states (bound after bound, N each):
        ½ of Σ (f̄_k - ref_k)² + r Σ (f̄_{j+1} - f̄_j)², r = γ/T²."""
        N, r = self.N, self.gamma / self.T**2
        diag = np.tile(np.r_[np.full(N - 1, 1 + 2 * r), 1 + r], n)
        off = np.tile(np.r_[np.full(N - 1, -r), 0.0], n)[:-1]   # 0: no term between two bounds
        return box.band_of([diag, off])

    def _solve_banded(self, ref, lo, hi) -> MpcSolution:
        n, N, r = len(self.ids), self.N, self.gamma / self.T**2
        why = self.mpc.unsolvable(self.state, ref, np.ones_like(ref), lo, hi)
        if why:
            return MpcSolution(False, why, None, None)
        # f̄_k (k = 1..N) ends interval k-1 (columns n..2n) and starts interval k (columns 0..n)
        ub, lb = hi[:, n:2 * n].copy(), lo[:, n:2 * n].copy()
        ub[:-1] = np.minimum(ub[:-1], hi[1:, :n])
        lb[:-1] = np.maximum(lb[:-1], lo[1:, :n])
        g = -ref.T.copy()                                  # (n, N), bound after bound
        g[:, 0] -= r * self.state
        warm = None
        if self._partition is not None:
            p = self._partition.reshape(n, N)
            warm = np.hstack([p[:, 1:], p[:, -1:]]).ravel()
        res = box.solve_box_qp(self._band, g.ravel(), lb.T.ravel(), ub.T.ravel(), warm,
                               max_iter=4 * N)
        if not res.ok:
            self._partition = None
            return MpcSolution(False, "banded active set did not converge", None, None,
                               res.iterations)
        self._partition = res.partition
        X = np.vstack([self.state, res.x.reshape(n, N).T])
        return MpcSolution(True, "solved", np.diff(X, axis=0), X, res.iterations)

    # -- one tick ----------------------------------------------------------------------------
    def _bounds(self, w: np.ndarray):
        n, nc, N = len(self.ids), self.coupling.shape[0], self.N
        hi_f = np.maximum(w - self.margin, 0.0)
        lo = np.hstack([np.zeros((N, 2 * n)), np.full((N, 2 * nc), -np.inf)])
        hi = np.hstack([hi_f, hi_f, np.zeros((N, 2 * nc))])
        return lo, hi

    def _safe(self, w0: np.ndarray, current: np.ndarray | None) -> np.ndarray:
        f = w0.copy() if current is None else np.minimum(current, w0)
        f = np.maximum(f, 0.0)
        if self.coupling.shape[0]:
            bad = fo.matmul(self.coupling, f) > CHECK_TOL
            if np.any(bad):
                f[np.any(self.coupling[bad] > 0, axis=0)] = 0.0
                if np.any(fo.matmul(self.coupling, f) > CHECK_TOL):
                    f[:] = 0.0
        return f

    def _project(self, f: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """The committed f̄_1 moved into 0 ≤ f̄ ≤ hi, C f̄ ≤ 0 exactly (it is within OSQP's
        tolerance of it): clip, then lower the bounds with a positive coefficient in a violated
        coupling row by the excess (a few passes; the exact check follows)."""
        f = np.clip(f, 0.0, hi)
        for _ in range(5):
            ex = fo.matmul(self.coupling, f) if self.coupling.shape[0] else np.zeros(0)
            if not np.any(ex > 0):
                break
            for r in np.flatnonzero(ex > 0):
                cp = np.maximum(self.coupling[r], 0.0)
                f = np.clip(f - ex[r] * cp / fo.dot(cp, cp), 0.0, hi)
        return f

    def step(self, preview: ForceLimitPreview, t: float) -> tuple[SmoothedForceLimits, StepReport]:
        """One MPC step at time t from ``preview`` (validated by the caller, ids ⊇ self.ids)."""
        rep = StepReport()
        cols = [preview.ids.index(i) for i in self.ids]
        vals = preview.values[:, cols]
        tabs = preview.stamp + preview.times
        N, T = self.N, self.T
        w = interval_values(tabs, vals, t, T, N, np.minimum)          # (N, n) worst per interval
        ref = grid_values(tabs, vals, t, T, N)[1:]                    # (N, n) x^m_j, j = 1..N
        ref = np.minimum(np.minimum(ref, w), np.vstack([w[1:], w[-1:]]))  # admissible at t_j
        weights = np.ones_like(ref)
        if self.state is None:
            # start at the lowest value of the horizon: constant at it is feasible for the whole
            # preview, the MPC then rises to the bound smoothly
            self.state = self._safe(w.min(axis=0), None)
            rep.status = "initialised"
        lo, hi = self._bounds(w)
        c0 = self.mpc.const_rows0          # rows of I_0 fixed by the state: checked unmargined
        hi[0, c0] = np.hstack([w[0], w[0], np.zeros(2 * self.coupling.shape[0])])[c0]
        sol = (self._solve_banded(ref, lo, hi) if self.banded
               else self.mpc.solve(self.state, ref, weights, lo, hi))
        if sol.ok:
            X, U = sol.X, sol.U.copy()
            X[1] = self._project(X[1], np.minimum(w[0], w[1]) if N > 1 else w[0])
            U[0] = X[1] - X[0]
            nc = self.coupling.shape[0]
            lo_x = np.hstack([np.zeros((2, 2 * len(self.ids))), np.full((2, 2 * nc), -np.inf)])
            hi_x = np.hstack([w[:2], w[:2], np.zeros((2, 2 * nc))]) if N > 1 else None
            if N > 1 and not self.mpc.check_step(X[0], U[0], X[1], lo_x, hi_x, CHECK_TOL):
                sol.ok, sol.status = False, "committed step fails the exact check"
        if not sol.ok:
            rep.status = f"fallback:{sol.status}"
            rep.events.append(f"force MPC {sol.status} at t={t:.3f}: safe bound used")
            f0 = self._safe(w[0], self.state)
            self.state = f0
            X = np.tile(f0, (N + 1, 1))
            U = np.zeros((N, len(self.ids)))
        else:
            rep.iterations = sol.iterations
            self.state = X[1].copy()
        rates = np.vstack([U / T, np.zeros((1, len(self.ids)))])
        times = T * np.arange(N + 1)
        return SmoothedForceLimits(t, self.ids, times, X, rates), rep
