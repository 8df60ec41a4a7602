"""The checker: is a smoothed bound ever less conservative than the raw one, at 1 ms resolution?

The smoothed outputs are evaluated exactly as the controller does (bounds.py ``at``: at instant t
the latest output stamped <= t, with its own model between samples), at every 1 ms instant, and
compared with the raw zero-order-hold schedule at that instant (jumps anywhere, also between
grid instants). Tolerance ``TOL`` (1e-9 in the bound's units) only absorbs floating-point rounding.

- force: violation if f̄(t) > f_max(t) + TOL or f̄(t) < -TOL (0 ≤ f_n ≤ f̄ must stay feasible);
- obstacle, per_axis: violation if s_i (x̄_i(t) - c_i(t)) < -TOL on some axis i (robot side s);
- obstacle, sphere: violation if r̄(t) < r + ‖x̄(t) - c(t)‖₂ - TOL (smoothed sphere ⊉ real one).
"""

from __future__ import annotations

import numpy as np

from smooth_constraint_control.qp_support import fixed_order as fo

TOL = 1e-9
DT_CHECK = 1e-3


def _instants(t0: float, t1: float, dt: float = DT_CHECK) -> np.ndarray:
    n = int(np.floor((t1 - t0) / dt + 1e-9))
    return np.round(t0 + dt * np.arange(n), 9)


def _raw(sched_t: np.ndarray, sched_v: np.ndarray, t: np.ndarray) -> np.ndarray:
    idx = np.maximum(np.searchsorted(sched_t, t, side="right") - 1, 0)
    return sched_v[idx]


def _which(outputs, t):
    """Index of the latest output stamped <= t (the one the consumer holds at t)."""
    stamps = np.array([o.stamp for o in outputs])
    return np.searchsorted(stamps, t + 1e-12, side="right") - 1


def force_violations(sched_t, sched_v, outputs, t_end: float, col: int = 0) -> int:
    """Number of 1 ms instants in [first stamp, t_end) where bound ``col`` is violated."""
    t = _instants(outputs[0].stamp, t_end)
    k = _which(outputs, t)
    raw = _raw(np.asarray(sched_t), np.asarray(sched_v), t)
    fb = np.array([outputs[ki].at(ti)[0][col] for ki, ti in zip(k, t)])
    return int(np.sum((fb > raw + TOL) | (fb < -TOL)))


def obstacle_violations(sched_t, sched_c, outputs, t_end: float, *, sides=None, radius=None,
                        col: int = 0) -> int:
    """Violating 1 ms instants of obstacle ``col``: per_axis with ``sides``, sphere with ``radius``."""
    t = _instants(outputs[0].stamp, t_end)
    k = _which(outputs, t)
    raw = _raw(np.asarray(sched_t), np.asarray(sched_c), t)          # (n_t, 3)
    bad = 0
    for ki, ti, c in zip(k, t, raw):
        o = outputs[ki]
        x = o.at(ti)[0][col]
        if radius is None:
            bad += bool(np.any(np.asarray(sides) * (x - c) < -TOL))
        else:
            rb = o.radius_at(ti, np.full(len(o.ids), radius))[0][col]
            bad += bool(rb < radius + fo.norm(x - c) - TOL)
    return bad


def rate_and_jerk(outputs, t_end: float, col: int = 0, kind: str = "force", T: float = 0.01):
    """(max |rate|, max |jerk|) of the smoothed bound as the controller evaluates it: the rate by
    first differences at 1 ms, the jerk by third differences of the values at the MPC grid (every
    T; a first-order force bound has no finite jerk at 1 ms, its rate steps every T). Obstacles:
    the largest over the three axes."""
    t = _instants(outputs[0].stamp, t_end)
    k = _which(outputs, t)
    v = np.array([outputs[ki].at(ti)[0][col] for ki, ti in zip(k, t)]).reshape(len(t), -1)
    d1 = np.diff(v, axis=0) / DT_CHECK
    every = int(round(T / DT_CHECK))
    d3 = np.diff(v[::every], n=3, axis=0) / T**3
    return float(np.abs(d1).max()), float(np.abs(d3).max())


def obstacle_overshoot(sched_t, sched_c, outputs, t_end: float, sides, preview_horizon: float,
                       col: int = 0) -> float:
    """Largest overshoot [m] of the smoothed centre ``col`` past its raw schedule ``sched_c``
    (K, 3) toward the robot:
    max over 1 ms instants t and axes i of s_i x̄_i(t) - m_i(t), m_i(t) = the largest s_i c_i of
    every raw value holding in [0, t_k + N_T] (t_k the stamp of the output in force at t: what
    its preview could show). ≤ 0 (up to rounding) with the overshoot cap (obstacle_mpc.py); eq. 19
    alone overshoots."""
    sched_t, sched_c = np.asarray(sched_t), np.asarray(sched_c)
    s = np.asarray(sides, float)
    t = _instants(outputs[0].stamp, t_end)
    k = _which(outputs, t)
    worst = -np.inf
    for ki, ti in zip(k, t):
        o = outputs[ki]
        seen = sched_c[: max(np.searchsorted(sched_t, o.stamp + preview_horizon, side="right"),
                             1)]
        m = (seen * s).max(axis=0)
        worst = max(worst, float(np.max(s * o.at(ti)[0][col] - m)))
    return worst
