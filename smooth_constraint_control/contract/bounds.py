"""Core (ROS-free) values of the topic contract: previewed raw bounds and smoothed bounds.

Previews (``/constraints/force_limit_preview``, ``/constraints/obstacle_preview``) are
zero-order-hold schedules given by their breakpoints: the value at ``times[j]`` holds until
``times[j+1]``, the last one to the end of the horizon (DESIGN.md). Times are offsets in seconds
from ``stamp`` (sim time, seconds).

Smoothed bounds (``/constraints/smoothed_force_limits``, ``/constraints/smoothed_obstacles``,
``/constraints/smoothed_obstacle_radii``) hold the smoother's state now (point 0) and its
predicted plan (later points). A consumer evaluates them at its own tick time with the smoother's
own model between samples, so no step appears at the smoother's rate:

- force limit, first-order model (paper eq. 13): f̄(t) = f̄_k + ḟ_k (t - t_k);
- obstacle, triple integrator with piecewise-constant jerk (paper eq. 16):
  x(t) = x_k + ẋ_k τ + ẍ_k τ²/2 + j_k τ³/6, τ = t - t_k, with the jerk j_k = (ẍ_{k+1} - ẍ_k)/T
  read from the plan's next point (0 when the plan has a single point);
- radius (3-D formulation): r̄(t) = r̄_k + ṙ_k τ.

Beyond the first plan interval the same formulas are applied from the plan point whose time is
the latest not after t (the plan carries position, velocity and acceleration at each point).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np


def _ro(a, dtype=float) -> np.ndarray:
    a = np.array(a, dtype=dtype)
    a.setflags(write=False)
    return a


# Times live on a nanosecond grid (stamps and offsets are integer ns in the messages); float
# rounding of t - stamp may land just below a breakpoint, so breakpoints are matched within half a
# nanosecond: at the exact instant of a jump the new value is in force.
_HALF_NS = 0.5e-9


def _segment(times: np.ndarray, tau: float) -> int:
    """Index of the last breakpoint whose time is <= tau (0 if tau is before the first)."""
    return max(int(times.searchsorted(tau + _HALF_NS, side="right")) - 1, 0)


@dataclass(frozen=True)
class ForceLimitPreview:
    """Raw force-limit schedule f_max,i(stamp + times[j]) = values[j, i] (zero-order hold)."""

    stamp: float
    ids: tuple[str, ...]
    times: np.ndarray   # (K,) increasing offsets [s]
    values: np.ndarray  # (K, n) [N]

    def __post_init__(self):
        object.__setattr__(self, "ids", tuple(self.ids))
        object.__setattr__(self, "times", _ro(self.times))
        object.__setattr__(self, "values", _ro(np.reshape(self.values, (len(self.times), len(self.ids)))))

    def at(self, t: float) -> np.ndarray:
        """f_max at absolute time t (zero-order hold)."""
        return self.values[_segment(self.times, t - self.stamp)]


@dataclass(frozen=True)
class ObstaclePreview:
    """Raw obstacle schedule: centre of obstacle i at stamp + times[j] is positions[j, i]."""

    stamp: float
    ids: tuple[str, ...]
    times: np.ndarray      # (K,)
    positions: np.ndarray  # (K, n, 3) [m]

    def __post_init__(self):
        object.__setattr__(self, "ids", tuple(self.ids))
        object.__setattr__(self, "times", _ro(self.times))
        object.__setattr__(self, "positions",
                           _ro(np.reshape(self.positions, (len(self.times), len(self.ids), 3))))

    def at(self, t: float) -> np.ndarray:
        """Obstacle centres (n, 3) at absolute time t (zero-order hold)."""
        return self.positions[_segment(self.times, t - self.stamp)]


@dataclass(frozen=True)
class SmoothedForceLimits:
    """Smoothed force limits f̄ (point 0 = now) and the plan; see the module docstring."""

    stamp: float
    ids: tuple[str, ...]
    times: np.ndarray   # (P,) offsets, times[0] == 0
    values: np.ndarray  # (P, n) f̄ [N]
    rates: np.ndarray   # (P, n) ḟ [N/s]

    def __post_init__(self):
        object.__setattr__(self, "ids", tuple(self.ids))
        P, n = len(self.times), len(self.ids)
        object.__setattr__(self, "times", _ro(self.times))
        object.__setattr__(self, "values", _ro(np.reshape(self.values, (P, n))))
        object.__setattr__(self, "rates", _ro(np.reshape(self.rates, (P, n))))

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(f̄, ḟ) at absolute time t with the first-order model of eq. 13."""
        tau = t - self.stamp
        j = _segment(self.times, tau)
        dt = tau - self.times[j]
        return self.values[j] + self.rates[j] * dt, self.rates[j].copy()


@dataclass(frozen=True)
class SmoothedObstacles:
    """Smoothed obstacle states (point 0 = now) and the plan; radii for the 3-D formulation."""

    stamp: float
    ids: tuple[str, ...]
    times: np.ndarray          # (P,)
    positions: np.ndarray      # (P, n, 3)
    velocities: np.ndarray     # (P, n, 3)
    accelerations: np.ndarray  # (P, n, 3)
    radii: np.ndarray | None = None       # (P, n) smoothed radius, None = raw radius
    radius_rates: np.ndarray | None = None  # (P, n)
    extra: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "ids", tuple(self.ids))
        P, n = len(self.times), len(self.ids)
        object.__setattr__(self, "times", _ro(self.times))
        for name in ("positions", "velocities", "accelerations"):
            object.__setattr__(self, name, _ro(np.reshape(getattr(self, name), (P, n, 3))))
        if self.radii is not None:
            object.__setattr__(self, "radii", _ro(np.reshape(self.radii, (P, n))))
            rates = np.zeros((P, n)) if self.radius_rates is None else self.radius_rates
            object.__setattr__(self, "radius_rates", _ro(np.reshape(rates, (P, n))))

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, acceleration), each (n, 3), at absolute time t (eq. 16 model):

            x = x_k + ẋ_k τ + ẍ_k τ²/2 + j_k τ³/6,  ẋ = ẋ_k + ẍ_k τ + j_k τ²/2,  ẍ = ẍ_k + j_k τ,

        each sum in this order, the position and the velocity (and their terms) as one stacked
        array (:attr:`_terms`). The arrays are read-only; the last evaluation is kept, so a second
        call at the same t (the in-process loop's record after the controller) returns it."""
        last = self.__dict__.get("_last_at")
        if last is not None and last[0] == t:
            return last[1]
        terms = self._terms
        tau = t - self.stamp
        j = _segment(self.times, tau)
        dt = tau - self.times[j]
        x, aj = terms[0][j], terms[1][j]         # [x_k, ẋ_k, ẍ_k], [ẍ_k, j_k]
        pv = x[:2] + x[1:] * dt                  # [x_k + ẋ_k τ, ẋ_k + ẍ_k τ]
        pv += aj * dt**2 / 2                     # + [ẍ_k τ²/2, j_k τ²/2]
        pv[0] += aj[1] * dt**3 / 6               # + j_k τ³/6
        acc = x[2] + aj[1] * dt
        pv.setflags(write=False)
        acc.setflags(write=False)
        out = (pv[0], pv[1], acc)
        object.__setattr__(self, "_last_at", (t, out))
        return out

    @cached_property
    def _terms(self) -> tuple[np.ndarray, np.ndarray]:
        """([x_k, ẋ_k, ẍ_k], [ẍ_k, j_k]) per plan point k, stacked (P, 3 | 2, n, 3), with the jerk
        j_k = (ẍ_{k+1} - ẍ_k)/(t_{k+1} - t_k) of each interval (0 after the last point); once."""
        acc = self.accelerations
        jerk = np.zeros_like(acc)
        if len(self.times) > 1:
            jerk[:-1] = (acc[1:] - acc[:-1]) / np.diff(self.times)[:, None, None]
        return (np.stack((self.positions, self.velocities, acc), axis=1),
                np.stack((acc, jerk), axis=1))

    def radius_at(self, t: float, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(r̄, ṙ) at absolute time t; the raw radii (and zero rate) when no radius is published."""
        if self.radii is None:
            return np.asarray(raw, dtype=float), np.zeros(len(self.ids))
        tau = t - self.stamp
        j = _segment(self.times, tau)
        return self.radii[j] + self.radius_rates[j] * (tau - self.times[j]), self.radius_rates[j].copy()
