"""Playback of a scenario: its schedules at step k, and the previews every MPC step (no ROS).

The sim_bridge publishes these previews (``/constraints/force_limit_preview``,
``/constraints/obstacle_preview``, DESIGN.md); the in-process loop hands them to the smoother
directly.
"""

from __future__ import annotations

import numpy as np

from .bounds import ForceLimitPreview, ObstaclePreview
from .scenario import NS, Scenario, to_ns


class ScenarioPlayer:
    """The scenario's schedules at step k, and the previews over [t_k, t_k + N_T] every MPC step.

    Previews are zero-order-hold breakpoints (DESIGN.md, docs/lockstep_protocol.md): point 0 at
    offset 0 holds the value in force at t_k; every schedule entry whose time lies in
    (t_k, t_k + N_T] adds a point at its exact offset (a jump between two grid instants is a point
    at the jump); the last point holds to the end of the horizon. All bounds (resp. obstacles) of
    a preview share its breakpoints: the union of their entry times.
    """

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self._dt_ns = scenario.dt_ns
        self._preview_horizon_ns = to_ns(scenario.preview_horizon)
        self._every = scenario.mpc_every
        self._positions = (None, None)     # (k, obstacle_positions(k)): asked twice per step

    def t_ns(self, k: int) -> int:
        return k * self._dt_ns

    def time(self, k: int) -> float:
        """Sim time of step k [s]."""
        return self.t_ns(k) / NS

    def is_mpc_step(self, k: int) -> bool:
        return k % self._every == 0

    def obstacle_positions(self, k: int) -> np.ndarray:
        """(n, 3) obstacle centres in force at step k (read-only: the last step's array is kept
        for the next reader of the same step, the world's mocap bodies and the loop's record)."""
        last_k, last = self._positions
        if last_k == k:
            return last
        out = np.array([o.schedule.at(self.t_ns(k)) for o in self.scenario.obstacles]).reshape(-1, 3)
        out.flags.writeable = False
        self._positions = (k, out)
        return out

    def force_limits(self, k: int) -> np.ndarray:
        """(n,) raw f_max in force at step k."""
        return np.array([s.at(self.t_ns(k))[0] for s in self.scenario.force_limits.values()])

    def preview_points(self) -> tuple[set[int], set[int]]:
        """The numbers of breakpoints the force-limit and the obstacle previews of this run
        take, over its MPC steps from 0 to the final state's."""
        force = list(self.scenario.force_limits.values())
        obstacles = [o.schedule for o in self.scenario.obstacles]
        f, o = set(), set()
        # after the last jump has left the horizon every preview has one point: no need to look
        # further (a run until stopped has no end to look at)
        last = max((t for s in force + obstacles for t in s.times_ns), default=0)
        end = min(self.scenario.n_steps, (last + self._preview_horizon_ns) // self._dt_ns + self._every)
        for k in range(0, end + 1, self._every):
            t0 = self.t_ns(k)
            f.add(len(self._breakpoints(force, t0)))
            o.add(len(self._breakpoints(obstacles, t0)))
        return f, o

    def _breakpoints(self, schedules, t0: int) -> list[int]:
        hi = t0 + self._preview_horizon_ns
        pts = {t0}
        for s in schedules:
            pts.update(s.jumps_in(t0, hi))
        return sorted(pts)

    def force_preview(self, k: int) -> ForceLimitPreview:
        t0 = self.t_ns(k)
        scheds = list(self.scenario.force_limits.values())
        bps = self._breakpoints(scheds, t0)
        values = np.array([[s.at(t)[0] for s in scheds] for t in bps]).reshape(len(bps), len(scheds))
        return ForceLimitPreview(t0 / NS, self.scenario.force_bound_ids,
                                 np.array([(t - t0) / NS for t in bps]), values)

    def obstacle_preview(self, k: int) -> ObstaclePreview:
        t0 = self.t_ns(k)
        scheds = [o.schedule for o in self.scenario.obstacles]
        bps = self._breakpoints(scheds, t0)
        pos = np.array([[s.at(t) for s in scheds] for t in bps]).reshape(len(bps), len(scheds), 3)
        return ObstaclePreview(t0 / NS, self.scenario.obstacle_ids,
                               np.array([(t - t0) / NS for t in bps]), pos)
