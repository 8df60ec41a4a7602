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

from .obstacle_table import ObstacleState, ObstacleTable

__all__ = ["BoundInputs", "Issue", "ObstacleState", "ObstacleTable", "OK", "WARN", "ERROR"]

OK, WARN, ERROR = 0, 1, 2


@dataclass(frozen=True)
class Issue:
    level: int
    key: str
    message: str


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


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
        K = len(self.obstacle_ids)
        self._ids = tuple(self.obstacle_ids)
        self._raw = _read_only(np.array([self.raw_radius[o] for o in self.obstacle_ids], float))
        self._zeros, self._fresh = _read_only(np.zeros(K)), _read_only(np.zeros(K, bool))
        self._all = _read_only(np.ones(K, bool))
        # each obstacle's last evaluated centre and radius (known: evaluated once at least);
        # arrays replaced, never written in place (they may be a table's own)
        self._last_centre, self._last_radius = np.zeros((K, 3)), np.zeros(K)
        self._known = np.zeros(K, bool)
        self._rows_cache = None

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
    def evaluate(self, t: float) -> tuple[ObstacleTable, dict[str, float], list[Issue]]:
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

    def _evaluate_obstacles(self, t, issues) -> ObstacleTable:
        """The configured obstacles at t as one table (configured order), each from the
        message's row (its own radii, else the radii topic's, else the raw radius; never below
        the raw one) or, when missing or stale, held still at its last state, inflated."""
        ids, K = self.obstacle_ids, len(self.obstacle_ids)
        s = self.obstacles
        if not ids:
            return self._held(np.zeros(0, bool))
        if s is None:
            issues.append(Issue(ERROR, "smoothed_obstacles",
                                "no smoothed obstacles received: obstacles not constrained"))
            return self._held(np.zeros(K, bool))
        if t - s.stamp > self.timeout:
            issues.append(Issue(ERROR, "smoothed_obstacles",
                                f"smoothed obstacles stale ({t - s.stamp:.3f} s old > "
                                f"{self.timeout} s): held still, radius +{self.stale_inflation} m"))
            return self._held(self._known)
        pos, vel, acc = s.at(t)
        radii_now = self._radii_at(t, issues)
        rows, same, raw_of_message = self._message_rows(s)
        raw = self._raw
        if s.radii is not None:     # the message's own radii, once for all its obstacles
            r_all, rd_all = s.radius_at(t, raw_of_message)
            radius, rate = r_all[rows], rd_all[rows]
        elif radii_now:
            radius, rate = raw.copy(), np.zeros(K)
            for k, oid in enumerate(ids):
                if oid in radii_now:
                    radius[k], rate[k] = radii_now[oid]
        else:
            radius, rate = raw, self._zeros    # (never written: shared)
        if radius is not raw:
            low = radius < raw      # never less conservative than the raw sphere
            if low.any():
                radius, rate = np.where(low, raw, radius), np.where(low, 0.0, rate)
        if same:    # (rows of at()'s read-only arrays: nobody can write them, so no copies)
            centre, velocity, acceleration = pos, vel, acc
        else:
            centre, velocity, acceleration = pos[rows], vel[rows], acc[rows]
        found = self._all if same else rows >= 0
        if not found.all():
            return self._with_missing(found, centre, velocity, acceleration, radius, rate, issues)
        # (the last state: these arrays themselves, never written in place)
        self._last_centre, self._last_radius, self._known = centre, radius, self._all
        return ObstacleTable.trusted(self._ids, centre, velocity, acceleration, radius, rate,
                                     self._fresh)

    def _with_missing(self, found, centre, velocity, acceleration, radius, rate, issues):
        """The table when some configured obstacles are missing from the message: those held
        still at their last state, inflated (ERROR each), or left out if never received."""
        ids = self.obstacle_ids
        for k in np.flatnonzero(~found):
            issues.append(Issue(ERROR, "smoothed_obstacles",
                                f"obstacle '{ids[k]}' missing from smoothed obstacles"
                                + (": held still, inflated" if self._known[k]
                                   else ": not constrained")))
        keep = np.flatnonzero(found | self._known)
        f = found[:, None]
        held_centre = np.where(f, centre, self._last_centre)
        table = ObstacleTable(
            [ids[k] for k in keep], held_centre[keep], np.where(f, velocity, 0.0)[keep],
            np.where(f, acceleration, 0.0)[keep],
            np.where(found, radius, self._last_radius + self.stale_inflation)[keep],
            np.where(found, rate, 0.0)[keep], ~found[keep])
        self._last_centre = held_centre     # (fresh arrays: the last state, never written)
        self._last_radius = np.where(found, radius, self._last_radius)
        self._known = found | self._known
        return table

    def _held(self, mask: np.ndarray) -> ObstacleTable:
        """The obstacles of ``mask`` (configured order) held still at their last evaluated
        centre, radius + stale_inflation, flagged stale."""
        k = np.flatnonzero(mask)
        return ObstacleTable([self.obstacle_ids[i] for i in k], self._last_centre[k],
                             np.zeros((len(k), 3)), np.zeros((len(k), 3)),
                             self._last_radius[k] + self.stale_inflation, np.zeros(len(k)),
                             np.ones(len(k), bool))

    def _message_rows(self, s: SmoothedObstacles):
        """(the message row of each configured obstacle, -1 if missing; whether the message's
        ids are the configured ones in order; the raw radius of each message obstacle), kept
        for the message's ids (they rarely change)."""
        held = self._rows_cache
        if held is not None and (held[0] is s.ids or held[0] == s.ids):
            return held[1:]
        row = {oid: i for i, oid in enumerate(s.ids)}
        rows = np.array([row.get(oid, -1) for oid in self.obstacle_ids], np.int64)
        same = s.ids == self._ids
        raw = np.array([self.raw_radius.get(o, 0.0) for o in s.ids])
        self._rows_cache = (s.ids, rows, same, raw)
        return rows, same, raw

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
