"""Smoothed obstacle positions by MPC (paper eq. 16-21), per axis or as a containing sphere.

Model (eq. 16) per axis: state [x, ẋ, ẍ], jerk input held over each step T = 10 ms, written in
the B-spline control points of :mod:`.bspline` (P_0..P_2 = the state now, one free point per
step). Cost (eq. 19), or with the dynamic weights of eq. 20-21 (``dynamic=True``), divided by α:

    Σ_{j=1..N} a_j (x_j - x^m_j)² + (β/α) Σ_{j=0..N-1} u_j²,   a_j = (max y - y_j + λ)/(max y - min y + λ)   (eq. 21)

with y = -s·x^m (s = the robot's side along the axis; the paper's case s = -1 gives y = x^m, so
a_j is largest where the obstacle is closest to the robot) and a_j = 1 for eq. 19.
The QPs themselves (OSQP, sparse or condensed form) are in :mod:`.obstacle_qp`.

**Never less conservative, at every instant.** The consumer evaluates segment j of the published
state with the model's own cubic (bounds.py: x_j, ẋ_j, ẍ_j and the jerk from the next point),
which is the B-spline segment with control points P_j..P_{j+3}; it lies in their convex hull.
Each segment j is bounded against *every* raw value holding anywhere in I_j = [t_j, t_{j+1}]
(:mod:`.sampling`: the value at t_j and each breakpoint inside, jumps between grid instants
included), so the bound holds at every instant of I_j, in particular at the controller's 1 ms
instants -- not only at the MPC's samples.

- ``per_axis`` (the paper's X̂ ≤ x^m of eq. 19, with the robot's side s_i ∈ {-1, +1} along
  axis i): s_i P_{i,k} ≥ s_i c_i for every raw c_i of every segment containing P_k, so
  s_i (x̄_i - c_i) ≥ 0 at every instant. With the **overshoot cap** (``overshoot_cap``, on by
  default; not in the paper) also s_i P_{i,k} ≤ m_i = max(s_i c_i over the horizon, s_i P_{i,0..2}):
  the smoothed centre never passes the most robot-side raw position it previews (eq. 19 alone
  overshoots it, and in E2 the tool then rides over the real sphere: docs/smoother.md). So
  x̄_i lies between c_i and the cap: on an axis where the raw value is constant over the horizon
  and x̄ has settled, x̄_i = c_i; on a moving axis, for a robot point with s_i p_i ≥ m_i,
  0 ≤ s_i (p_i - x̄_i) ≤ s_i (p_i - c_i). Then |p_i - x̄_i| ≤ |p_i - c_i| on every axis,
  ‖p - x̄‖ ≤ ‖p - c‖, and the smoothed sphere is at least as close as the real one. Conservative
  for such points (robot points beyond the obstacle's previewed reach on the axes it moves
  along); for any geometry use ``sphere``.
- ``sphere`` (any geometry): the centre follows eq. 19/20 without a side constraint (the
  unconstrained optimum: a banded linear solve, no QP), and a smoothed radius r̄ (first-order
  model, linear on each segment, like the force limit of eq. 13-14) is kept above the exact cover
  of each segment: e_{a,j} = max over its 4 control points P_{a,k} and every raw c_a holding in
  I_j of |P_{a,k} - c_a|, and r̄_j, r̄_{j+1} ≥ r + Σ_a e_{a,j} (a first-order MPC with these
  lower bounds, cost Σ (r̄_j - r)² + γ_r Σ ṙ_j², OSQP, :mod:`.linear_mpc`). For τ in I_j:
  c̄_a(τ) is in the hull of the P_{a,k}, so |c̄_a(τ) - c_a(τ)| ≤ e_{a,j}; r̄(τ) ≥ min(r̄_j, r̄_{j+1});
  hence r̄(τ) ≥ r + ‖c̄(τ) - c(τ)‖₁ ≥ r + ‖c̄(τ) - c(τ)‖₂: the smoothed sphere contains the real
  one, whatever the robot's geometry.

**Exact commit.** The committed step is made exact after each solve: per axis the one new fixed
control point P_3 is clipped to its bound; for the sphere P_3 is moved toward the hull of
P_0..P_2 only as far as the fixed r̄_0 needs (usually not at all: the radius plan carries a small
margin), and r̄_1 is raised if needed to cover segment 0 and the fixed points of segment 1. So the next state passes the next start check unless the
preview changes without warning.

**Fallbacks (reported, never an exception).** A solver status other than optimal: the previous plan is
continued one step if its next point passes the exact bound, otherwise the safe stop. A state
that already violates the preview (a jump with no warning inside segments 0..2): the safe stop.
Safe stop: per axis the current position, or the most robot-side raw position of I_0 where it
violates; for the sphere the current centre with the radius grown to contain every raw centre of
I_0; zero derivatives; the MPC restarts from it. Either is never less conservative than the raw
bound now.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .solvers.bspline import point_bounds, points_to_states, state_to_points
from .force_limit_mpc import CHECK_TOL, StepReport
from .solvers.linear_mpc import LinearMpc
from .solvers.obstacle_qp import SOLVERS, AxisModel, AxisQp
from .sampling import TIME_TOL, grid_values, interval_values

FORMULATIONS = ("per_axis", "sphere")
# [m] added to the radius cover (less where the cover itself is smaller, so a sphere at rest keeps
# its radius): absorbs the tick-to-tick change of the next control point of the centre's plan,
# so r̄_0 covers the new segment 0 without moving P_3 (see _fit_segment0)
RADIUS_MARGIN = 1e-4


def dynamic_weights(xm: np.ndarray, side: np.ndarray, lam: float) -> np.ndarray:
    """Eq. 21 per axis: a_j = (max y - y_j + λ)/(max y - min y + λ), y = -side·x^m; (N, 3)."""
    y = -xm * side
    return (y.max(axis=0) - y + lam) / (y.max(axis=0) - y.min(axis=0) + lam)


def segment_cover(P: np.ndarray, cmin: np.ndarray, cmax: np.ndarray) -> np.ndarray:
    """Σ_a e_{a,j}, e_{a,j} = max over the control points P_{a,j..j+3} and the raw values
    c_a ∈ [cmin, cmax] of segment j of |P - c|; P (n+3, 3), cmin / cmax (n, 3) -> (n,)."""
    n = cmin.shape[0]
    Pk = P[np.arange(n)[:, None] + np.arange(4)[None, :]]          # (n, 4, 3)
    return np.maximum(Pk.max(axis=1) - cmin, cmax - Pk.min(axis=1)).sum(axis=1)


class ObstacleStep(NamedTuple):
    times: np.ndarray           # (N+1,) offsets
    positions: np.ndarray       # (N+1, 3)
    velocities: np.ndarray
    accelerations: np.ndarray
    radii: np.ndarray | None    # (N+1,) sphere formulation
    radius_rates: np.ndarray | None
    report: StepReport


class ObstacleMpc:
    """The MPC of one obstacle: 3 axes (+ the radius for ``sphere``)."""

    def __init__(self, radius: float, N: int, T: float, alpha: float, beta: float, sides, *,
                 dynamic: bool = False, lam: float = 0.01, formulation: str = "per_axis",
                 overshoot_cap: bool = True, radius_rate_weight: float = 0.1, solver: str = "banded",
                 radius_form: str = "sparse"):
        if formulation not in FORMULATIONS:
            raise ValueError(f"formulation must be one of {FORMULATIONS}")
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}")
        self.r, self.N, self.T = float(radius), int(N), float(T)   # N >= 4: SmootherConfig
        self.sides = np.asarray(sides, float).reshape(3)
        if not np.all(np.isin(self.sides, (-1.0, 1.0))):
            raise ValueError(f"sides must be -1 or +1 per axis, got {list(self.sides)}")
        self.dynamic, self.lam, self.formulation = bool(dynamic), float(lam), formulation
        self.overshoot_cap = bool(overshoot_cap)
        rho = (beta / alpha) / T**6
        self.sphere = formulation == "sphere"
        if self.sphere:
            self._model = AxisModel(self.N, rho)
            one = np.ones((1, 1))
            # radius, first-order model r̄_{j+1} = r̄_j + ṙ_j T; rows of interval j: r̄_j, r̄_{j+1}
            self._radius = LinearMpc(one, one, one, np.array([radius_rate_weight / T**2]),
                                     np.ones((2, 1)), np.array([[0.0], [1.0]]), self.N, radius_form)
        else:
            self._axes = [AxisQp(self.N, rho, s, solver) for s in self.sides]
        self.reset()

    def reset(self) -> None:
        self.pos = self.vel = self.acc = None
        self.rbar = self.r
        self._plan = None          # last good free control points (N, 3)
        if self.sphere:
            self._radius.reset()
        else:
            for ax in self._axes:
                ax.reset()

    # -- one tick ----------------------------------------------------------------------------
    def step(self, tabs: np.ndarray, cents: np.ndarray, t: float) -> ObstacleStep:
        """One MPC step at t; ``tabs`` (K,) absolute breakpoint times, ``cents`` (K, 3) centres."""
        rep = StepReport()
        N, T = self.N, self.T
        if self.pos is None:
            self._init(tabs, cents, t)
            rep.status = "initialised"
        P0 = state_to_points(self.pos, self.vel, self.acc, T)           # (3 points, 3 axes)
        xm = grid_values(tabs, cents, t, T, N)[1:]                       # (N, 3) x^m_j
        w = dynamic_weights(xm, self.sides, self.lam) if self.dynamic else np.ones((N, 3))
        if self.sphere:
            P, radii = self._step_sphere(tabs, cents, t, P0, xm, w, rep)
        else:
            P, radii = self._step_axes(cents, tabs, t, P0, xm, w, rep), None
        x, v, a = points_to_states(P, T)                                 # (N+1, 3)
        self.pos, self.vel, self.acc = x[1].copy(), v[1].copy(), a[1].copy()
        rrates = None
        if self.sphere:
            self.rbar = float(radii[1])
            rrates = np.append(np.diff(radii) / T, 0.0)
        return ObstacleStep(T * np.arange(N + 1), x, v, a, radii, rrates, rep)

    def _init(self, tabs, cents, t):
        if self.sphere:
            k = max(np.searchsorted(tabs, t + TIME_TOL, side="right") - 1, 0)
            self.pos = cents[k].copy()
            self.rbar = self.r + float(np.abs(cents - self.pos).sum(axis=1).max())
        else:
            self.pos = (cents * self.sides).max(axis=0) * self.sides    # most robot-side value
        self.vel, self.acc = np.zeros(3), np.zeros(3)

    # -- per axis (eq. 19/20 with the one-sided bound) -------------------------------------------
    def _step_axes(self, cents, tabs, t, P0, xm, w, rep):
        N = self.N
        seg = interval_values(tabs, cents * self.sides, t, self.T, N, np.maximum)   # s·c worst
        bnd = point_bounds(seg)                                          # (N+3, 3) s·P ≥ bnd
        # the cap s·P ≤ max(most robot-side raw value of the horizon, the fixed points now)
        cap = np.maximum(seg.max(axis=0), (P0 * self.sides).max(axis=0)) if self.overshoot_cap \
            else np.full(3, np.inf)
        P = np.zeros((N + 3, 3))
        P[:3] = P0
        for ax in range(3):
            s = self.sides[ax]
            tol = CHECK_TOL * (1 + np.abs(bnd[:3, ax]))
            if np.any(s * P0[:, ax] < bnd[:3, ax] - tol):
                P[:, ax] = self._stop_axis(ax, seg, rep, t, "start_violated")
                continue
            res = self._axes[ax].solve(P0[:, ax], xm[:, ax], w[:, ax], bnd[3:, ax],
                                       np.full(N, cap[ax]), multipliers=False)
            if res.ok:
                rep.iterations = max(rep.iterations, res.iterations)
                free = res.x.copy()
            elif self._plan is not None and s * self._plan[1, ax] >= bnd[3, ax]:
                free = np.concatenate([self._plan[1:, ax], self._plan[-1:, ax]])
                self._note(rep, f"obstacle MPC axis {ax} {res.status} at t={t:.3f}: "
                                f"previous plan continued")
            else:
                P[:, ax] = self._stop_axis(ax, seg, rep, t, res.status)
                continue
            free[0] = min(max(s * free[0], bnd[3, ax]), max(cap[ax], bnd[3, ax])) * s  # exact P_3
            P[3:, ax] = free
        self._plan = P[3:].copy()
        return P

    def _stop_axis(self, ax, seg, rep, t, why):
        """Safe stop of one axis: hold (or move to the worst raw value of I_0), at rest."""
        s = self.sides[ax]
        p = max(s * self.pos[ax], seg[0, ax]) * s
        self.pos[ax], self.vel[ax], self.acc[ax] = p, 0.0, 0.0
        self._axes[ax].reset()
        self._note(rep, f"obstacle MPC axis {ax} {why} at t={t:.3f}: safe bound used", stop=True)
        return np.full(self.N + 3, p)

    # -- sphere (centre by eq. 19/20, radius covering it) ----------------------------------------
    def _step_sphere(self, tabs, cents, t, P0, xm, w, rep):
        N, T, m = self.N, self.T, self._model
        cmin = interval_values(tabs, cents, t, T, N, np.minimum)
        cmax = interval_values(tabs, cents, t, T, N, np.maximum)
        if self.r + segment_cover(np.vstack([P0, P0[-1:]]), cmin[:1], cmax[:1])[0] \
                > self.rbar + CHECK_TOL * (1 + self.rbar):
            return self._stop_sphere(tabs, cents, t, rep, "start_violated")
        P = np.vstack([P0, np.column_stack([m.unconstrained(P0[:, a], xm[:, a], w[:, a])
                                            for a in range(3)])])
        P[3] = self._fit_segment0(P, cmin[:1], cmax[:1])
        cover = segment_cover(P, cmin, cmax)                             # (N,) per segment
        need = self.r + cover + np.minimum(cover, RADIUS_MARGIN)
        lo = np.column_stack([need, need])
        lo[0, 0] = -np.inf                     # r̄_0 is the state (checked above)
        sol = self._radius.solve(np.array([self.rbar]), np.full((N, 1), self.r), np.ones((N, 1)),
                                 lo, np.full((N, 2), np.inf))
        if sol.ok:
            rep.iterations = sol.iterations
            rb = sol.X[:, 0].copy()
        else:
            rb = np.full(N + 1, max(self.rbar, need.max()))
            self._note(rep, f"obstacle radius MPC {sol.status} at t={t:.3f}: radius held at the "
                            f"largest cover of the horizon")
        rb[1] = max(rb[1], need[0], need[1])   # exact: r̄_1 ends segment 0 and starts segment 1
        return P, rb

    def _fit_segment0(self, P, cmin0, cmax0) -> np.ndarray:
        """P_3 moved the least along the segment to its clip into the hull of P_0..P_2 so that
        r̄_0 (fixed) covers segment 0; P_3 itself when it already does."""
        want = P[3].copy()
        inside = np.clip(want, P[:3].min(axis=0), P[:3].max(axis=0))

        def fits(lmb):
            Q = P[:4].copy()
            Q[3] = want + lmb * (inside - want)
            return self.r + segment_cover(Q, cmin0, cmax0)[0] <= self.rbar

        if fits(0.0):
            return want
        lo, hi = 0.0, 1.0
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if fits(mid) else (mid, hi)
        return want + hi * (inside - want)

    def _stop_sphere(self, tabs, cents, t, rep, why):
        k0 = max(np.searchsorted(tabs, t + TIME_TOL, side="right") - 1, 0)
        k1 = max(np.searchsorted(tabs, t + self.T + TIME_TOL, side="right") - 1, 0)
        held = cents[k0:k1 + 1]                                          # raw centres of I_0
        self.rbar = max(self.rbar, self.r + float(np.abs(held - self.pos).sum(axis=1).max()))
        self.vel, self.acc = np.zeros(3), np.zeros(3)
        self._radius.reset()
        self._note(rep, f"obstacle MPC {why} at t={t:.3f}: safe bound used", stop=True)
        return np.tile(self.pos, (self.N + 3, 1)), np.full(self.N + 1, self.rbar)

    @staticmethod
    def _note(rep: StepReport, text: str, stop: bool = False) -> None:
        rep.events.append(text)
        if stop or rep.status in ("solved", "initialised"):
            rep.status = "fallback:" + text.split(" at t=")[0].replace("obstacle MPC ", "")
