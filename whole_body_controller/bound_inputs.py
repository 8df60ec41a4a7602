"""The smoothed bounds the controller consumes, validated, and evaluated at the tick time.

Holds the latest good ``SmoothedObstacles``, smoothed radii and ``SmoothedForceLimits`` (core
values of ``smooth_constraint_control.contract.bounds``) and evaluates them at the controller's own tick
time t with the smoother's model between samples (``.at(t)``, ``radius_at``), so no step appears at
the smoother's 10 ms rate.

Bad input (each returns an :class:`Issue` and the last good value is kept):

- NaN/inf values, shapes that do not match -> rejected;
- ids that are not configured (``obstacle_ids`` / force bound ids) -> those ids ignored (WARN);
- a stamp more than ``future_tolerance`` after the latest tick time, or older than the value held,
  or older than ``timeout`` on arrival -> rejected (WARN).

Stale data (the conservative behaviour, ERROR): when the newest value of a bound is older than
``timeout`` (sim time) at the tick,

- a force limit becomes f̄ = 0 (no pushing allowed; the contact force bound binds at 0);
- an obstacle is held still (zero velocity and acceleration) at its last evaluated position, with
  its radius inflated by ``stale_inflation``.

A force limit never received is 0 (ERROR); an obstacle never received is not constrained (ERROR:
its position is unknown, nothing conservative can be said).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smooth_constraint_control.contract.bounds import SmoothedForceLimits, SmoothedObstacles

OK, WARN, ERROR = 0, 1, 2


@dataclass(frozen=True)
class Issue:
    level: int
    key: str
    message: str


@dataclass
class ObstacleState:
    """One obstacle at the tick time: smoothed centre, velocity, acceleration, radius and rate."""

    centre: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    radius: float
    radius_rate: float
    stale: bool = False


def _finite(*arrays) -> bool:
    return all(a is None or bool(np.all(np.isfinite(np.asarray(a, float)))) for a in arrays)


class BoundInputs:
    def __init__(self, obstacle_ids, obstacle_radii, force_bound_ids, timeout: float = 0.1,
                 future_tolerance: float = 0.05, stale_inflation: float = 0.05):
        self.obstacle_ids = list(obstacle_ids)
        self.raw_radius = dict(zip(self.obstacle_ids, [float(r) for r in obstacle_radii]))
        self.force_bound_ids = list(dict.fromkeys(force_bound_ids))
        self.timeout = float(timeout)
        self.future_tolerance = float(future_tolerance)
        self.stale_inflation = float(stale_inflation)
        self.obstacles: SmoothedObstacles | None = None
        self.radii: SmoothedForceLimits | None = None
        self.force: SmoothedForceLimits | None = None
        self.now: float | None = None  # latest tick time seen
        self._last_obstacle: dict[str, ObstacleState] = {}

    def configure(self, cfg) -> None:
        """The live values: bound_timeout, future_tolerance, stale_inflation."""
        self.timeout = float(cfg.bound_timeout)
        self.future_tolerance = float(cfg.future_tolerance)
        self.stale_inflation = float(cfg.stale_inflation)

    # -- intake ------------------------------------------------------------------------------------
    def _check_stamp(self, what: str, stamp: float, held) -> Issue | None:
        if not np.isfinite(stamp):
            return Issue(WARN, what, f"{what}: stamp is not finite; ignored")
        if held is not None and stamp < held.stamp - 1e-12:
            return Issue(WARN, what, f"{what}: stamp {stamp:.3f} older than the held {held.stamp:.3f}; ignored")
        if self.now is not None:
            if stamp > self.now + self.future_tolerance:
                return Issue(WARN, what, f"{what}: stamp {stamp:.3f} is in the future "
                                         f"(now {self.now:.3f}); ignored")
            if stamp < self.now - self.timeout:
                return Issue(WARN, what, f"{what}: stamp {stamp:.3f} is older than the timeout "
                                         f"(now {self.now:.3f}); ignored")
        return None

    def set_obstacles(self, s: SmoothedObstacles) -> list[Issue]:
        what = "smoothed_obstacles"
        if not _finite(s.times, s.positions, s.velocities, s.accelerations, s.radii, s.radius_rates):
            return [Issue(WARN, what, f"{what}: NaN or inf; ignored")]
        bad = self._check_stamp(what, s.stamp, self.obstacles)
        if bad:
            return [bad]
        issues = []
        unknown = [i for i in s.ids if i not in self.raw_radius]
        if unknown:
            issues.append(Issue(WARN, what, f"{what}: unknown obstacle ids {unknown} ignored "
                                            f"(configured: {self.obstacle_ids})"))
        self.obstacles = s
        return issues

    def set_radii(self, s: SmoothedForceLimits) -> list[Issue]:
        """Smoothed radii (same layout as force limits: values = r̄, rates = ṙ)."""
        what = "smoothed_obstacle_radii"
        if not _finite(s.times, s.values, s.rates):
            return [Issue(WARN, what, f"{what}: NaN or inf; ignored")]
        if np.any(np.asarray(s.values) < 0):
            return [Issue(WARN, what, f"{what}: negative radius; ignored")]
        bad = self._check_stamp(what, s.stamp, self.radii)
        if bad:
            return [bad]
        self.radii = s
        unknown = [i for i in s.ids if i not in self.raw_radius]
        return [Issue(WARN, what, f"{what}: unknown obstacle ids {unknown} ignored")] if unknown else []

    def set_force_limits(self, s: SmoothedForceLimits) -> list[Issue]:
        what = "smoothed_force_limits"
        if not _finite(s.times, s.values, s.rates):
            return [Issue(WARN, what, f"{what}: NaN or inf; ignored")]
        bad = self._check_stamp(what, s.stamp, self.force)
        if bad:
            return [bad]
        self.force = s
        unknown = [i for i in s.ids if i not in self.force_bound_ids]
        return [Issue(WARN, what, f"{what}: unknown bound ids {unknown} ignored")] if unknown else []

    # -- evaluation --------------------------------------------------------------------------------
    def evaluate(self, t: float) -> tuple[dict[str, ObstacleState], dict[str, float], list[Issue]]:
        """Obstacles and force limits at tick time t, with the issues (stale, missing)."""
        self.now = t if self.now is None else max(self.now, t)
        issues: list[Issue] = []
        obstacles = self._evaluate_obstacles(t, issues)
        limits = self._evaluate_force(t, issues)
        return obstacles, limits, issues

    def _evaluate_force(self, t, issues) -> dict[str, float]:
        out = {bid: 0.0 for bid in self.force_bound_ids}
        if not self.force_bound_ids:
            return out
        s = self.force
        if s is None:
            issues.append(Issue(ERROR, "smoothed_force_limits",
                                "no smoothed force limit received: force bound 0 N"))
            return out
        if t - s.stamp > self.timeout:
            issues.append(Issue(ERROR, "smoothed_force_limits",
                                f"smoothed force limits stale ({t - s.stamp:.3f} s old > "
                                f"{self.timeout} s): force bound 0 N"))
            return out
        values, _ = s.at(t)
        for bid in self.force_bound_ids:
            if bid in s.ids:
                out[bid] = max(float(values[s.ids.index(bid)]), 0.0)
            else:
                issues.append(Issue(ERROR, "smoothed_force_limits",
                                    f"bound id '{bid}' missing from smoothed force limits: 0 N"))
        return out

    def _evaluate_obstacles(self, t, issues) -> dict[str, ObstacleState]:
        out: dict[str, ObstacleState] = {}
        if not self.obstacle_ids:
            return out
        s = self.obstacles
        stale = s is not None and t - s.stamp > self.timeout
        if s is None:
            issues.append(Issue(ERROR, "smoothed_obstacles",
                                "no smoothed obstacles received: obstacles not constrained"))
            return out
        if stale:
            issues.append(Issue(ERROR, "smoothed_obstacles",
                                f"smoothed obstacles stale ({t - s.stamp:.3f} s old > "
                                f"{self.timeout} s): held still, radius +{self.stale_inflation} m"))
            for oid in self.obstacle_ids:
                last = self._last_obstacle.get(oid)
                if last is not None:
                    out[oid] = ObstacleState(last.centre, np.zeros(3), np.zeros(3),
                                             last.radius + self.stale_inflation, 0.0, stale=True)
            return out
        pos, vel, acc = s.at(t)
        radii_now = self._radii_at(t, issues)
        row = {oid: i for i, oid in enumerate(s.ids)}
        if s.radii is not None:     # the message's own radii, once for all its obstacles
            r_all, rd_all = s.radius_at(t, [self.raw_radius.get(o, 0.0) for o in s.ids])
        for oid in self.obstacle_ids:
            i = row.get(oid)
            if i is None:
                last = self._last_obstacle.get(oid)
                issues.append(Issue(ERROR, "smoothed_obstacles",
                                    f"obstacle '{oid}' missing from smoothed obstacles"
                                    + (": held still, inflated" if last else ": not constrained")))
                if last is not None:
                    out[oid] = ObstacleState(last.centre, np.zeros(3), np.zeros(3),
                                             last.radius + self.stale_inflation, 0.0, stale=True)
                continue
            if s.radii is not None:
                radius, rate = float(r_all[i]), float(rd_all[i])
            elif oid in radii_now:
                radius, rate = radii_now[oid]
            else:
                radius, rate = self.raw_radius[oid], 0.0
            if radius < self.raw_radius[oid]:  # never less conservative than the raw sphere
                radius, rate = self.raw_radius[oid], 0.0
            # (rows of at()'s read-only arrays: nobody can write them, so no copies)
            st = ObstacleState(pos[i], vel[i], acc[i], radius, rate)
            out[oid] = st
            self._last_obstacle[oid] = st
        return out

    def _radii_at(self, t, issues) -> dict[str, tuple[float, float]]:
        s = self.radii
        if s is None:
            return {}
        if t - s.stamp > self.timeout:
            issues.append(Issue(ERROR, "smoothed_obstacle_radii",
                                f"smoothed radii stale: raw radius + {self.stale_inflation} m"))
            return {oid: (self.raw_radius[oid] + self.stale_inflation, 0.0)
                    for oid in self.obstacle_ids}
        values, rates = s.at(t)
        return {oid: (float(values[s.ids.index(oid)]), float(rates[s.ids.index(oid)]))
                for oid in self.obstacle_ids if oid in s.ids}
