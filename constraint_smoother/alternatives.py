"""The alternatives a user would reach for instead of the MPC, on the same preview, side by side.

All work on an *upper* bound y ≤ w(t) (a force limit; an obstacle axis is mapped to it with
y = -s·x, s = the robot's side). Each method computes its value at the MPC grid t_j = t + jT from
the same conservative per-interval worst values w_j (:mod:`.sampling`) and is published as
(value, rate = chord to the next grid value) so the controller's linear interpolation reproduces it.
They start early enough to finish by the step *where the preview allows it*; their violations are
measured by :mod:`.conservativeness`, not hidden:

- ``linear_ramp``: the slope-limited lower envelope y_j = min_i (p_i + ρ T |i - j|) over the
  horizon's point bounds p_i (a constant-rate ramp that reaches a drop exactly at the drop, like
  TSID's contact-removal ramp), rate ρ = ``ramp_rate``;
- ``quintic``: for every drop a → b previewed at t_s the quintic blend b + (a - b)(1 - s(ξ)),
  s = 10ξ³ - 15ξ⁴ + 6ξ⁵, over [t_s - D, t_s]; for a rise the blend over [t_s, t_s + D];
  the minimum of all blends and the point bounds, D = ``window``;
- ``ruckig``: a jerk-limited trajectory (PyPI ruckig) from the current state to the earliest
  future value below it, synchronised to arrive at that step (``minimum_duration``), or to the
  raw value when it rises; limits ``v_max``, ``a_max``, ``j_max``; clipped to the raw value and
  to ``lower`` (0 for a force limit) where a too-short window makes it overshoot;
- ``lowpass``: first-order filter y ← y + (T/τ)(w(t + 3τ) - y) of the raw bound read 3τ ahead
  (a filter reaches 95 % in 3τ), clipped to the point bound now.
"""

from __future__ import annotations

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory

ALTERNATIVES = ("linear_ramp", "quintic", "ruckig", "lowpass")


def point_bounds(w_int: np.ndarray) -> np.ndarray:
    """Bound at grid point j = min of the intervals j-1 and j touching it; (N+1,)."""
    return np.minimum(np.concatenate([[w_int[0]], w_int]), np.concatenate([w_int, [w_int[-1]]]))


class UpperBoundAlternative:
    """One scalar upper bound smoothed by one of :data:`ALTERNATIVES` (state carried)."""

    def __init__(self, method: str, T: float, *, ramp_rate: float = 40.0, window: float = 0.5,
                 v_max: float = 50.0, a_max: float = 200.0, j_max: float = 2000.0, tau: float = 0.1,
                 lower: float | None = None):
        if method not in ALTERNATIVES:
            raise ValueError(f"method must be one of {ALTERNATIVES}")
        self.method, self.T = method, float(T)
        self.ramp_rate, self.window, self.tau = ramp_rate, window, tau
        self.lim = (v_max, a_max, j_max)
        self.lower = lower       # a hard lower limit of the bound (0 for a force limit)
        self.y = None
        self.state = None      # ruckig (p, v, a)

    def step(self, w_int: np.ndarray) -> tuple[float, float]:
        """(value now, rate over the next T) from the per-interval worst values (N,)."""
        p = point_bounds(np.asarray(w_int, float))
        T = self.T
        if self.method == "linear_ramp":
            j = np.arange(2)[:, None]
            i = np.arange(len(p))[None, :]
            y = (p[None, :] + self.ramp_rate * T * np.abs(i - j)).min(axis=1)
            if self.y is not None:      # rises: at most ρ per second from where it is
                y = np.minimum(y, self.y + self.ramp_rate * T * np.arange(2))
            self.y = float(y[1])
            return float(y[0]), float((y[1] - y[0]) / T)
        if self.method == "quintic":
            y = self._quintic(p)[:2]
            if self.y is not None and y[0] > self.y + 1e-12:
                # a rise whose step left the preview: blend from where the bound is now
                self.rise = (self.y, float(p[1]), 0) if getattr(self, "rise", None) is None else self.rise
            if getattr(self, "rise", None) is not None:
                a, b, k = self.rise
                xi = np.clip((np.arange(2) + k) * T / self.window, 0.0, 1.0)
                s = 10 * xi**3 - 15 * xi**4 + 6 * xi**5
                y = np.minimum(y, a + (b - a) * s)
                self.rise = None if xi[1] >= 1.0 else (a, b, k + 1)
            self.y = float(y[1])
            return float(y[0]), float((y[1] - y[0]) / T)
        if self.method == "lowpass":
            lead = min(int(round(3 * self.tau / T)), len(p) - 1)
            if self.y is None:
                self.y = float(p[0])
            y0 = min(self.y, float(p[0]))
            y1 = y0 + (T / self.tau) * (float(p[min(lead + 1, len(p) - 1)]) - y0)
            y1 = min(y1, float(p[1]))
            self.y = y1
            return y0, (y1 - y0) / T
        return self._ruckig(p)

    def _quintic(self, p):
        T, D = self.T, self.window
        n = len(p)
        tj = T * np.arange(n)
        y = p.copy()
        for j in range(1, n):
            a, b = p[j - 1], p[j]
            if b < a:        # drop at t_j: blend over [t_j - D, t_j]
                xi = np.clip((tj - (tj[j] - D)) / D, 0.0, 1.0)
                s = 10 * xi**3 - 15 * xi**4 + 6 * xi**5
                y = np.minimum(y, np.where(tj <= tj[j], b + (a - b) * (1 - s), np.inf))
            elif b > a:      # rise at t_j: blend over [t_j, t_j + D]
                xi = np.clip((tj - tj[j]) / D, 0.0, 1.0)
                s = 10 * xi**3 - 15 * xi**4 + 6 * xi**5
                y = np.minimum(y, np.where(tj >= tj[j], a + (b - a) * s, np.inf))
        return np.minimum(y, p)

    def _ruckig(self, p):
        T = self.T
        if self.state is None:
            self.state = (float(p[0]), 0.0, 0.0)
        x0, v0, a0 = self.state
        below = np.flatnonzero(p[1:] < x0 - 1e-12)
        if below.size:
            j = int(below[0]) + 1
            target, dur = float(p[j]), j * T
        else:
            target, dur = float(p[1]), 0.0
        inp = InputParameter(1)
        inp.current_position, inp.current_velocity, inp.current_acceleration = [x0], [v0], [a0]
        inp.target_position, inp.target_velocity, inp.target_acceleration = [target], [0.0], [0.0]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [self.lim[0]], [self.lim[1]], [self.lim[2]]
        if dur > 0:
            inp.minimum_duration = dur
        traj = Trajectory(1)
        res = Ruckig(1).calculate(inp, traj)
        if res not in (Result.Working, Result.Finished):
            x1, v1, a1 = min(x0, float(p[1])), 0.0, 0.0
        else:
            x1, v1, a1 = (float(v[0]) for v in traj.at_time(min(T, traj.duration)))
        x1 = min(x1, float(p[1]))
        if self.lower is not None and x1 < self.lower:     # undershoot of a too-short window
            x1, v1, a1 = self.lower, 0.0, 0.0
        y0 = min(x0, float(p[0]))
        self.state = (x1, v1, a1)
        return y0, (x1 - y0) / T
