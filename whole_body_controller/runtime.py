"""The controller with its bound inputs and its lockstep gate: what the node runs, and what the
in-process loop (``system.closed_loop``) runs.

:class:`ControllerRuntime` = :class:`~.controller.WholeBodyController` +
:class:`~.bound_inputs.BoundInputs` + :class:`~.lockstep.LockstepGate`: feed it the smoothed
bounds as they arrive (core values of ``smooth_constraint_control.contract.bounds``) and the
states (:meth:`receive`); :meth:`answers` gives the states the gate lets through, each with its
tick result and issues (stale or missing bounds, bad input). The node only converts messages and
calls this, so a loop run in one process and the same loop over ROS give the same numbers.
"""

from __future__ import annotations

from typing import Iterator

from smooth_constraint_control.contract.bounds import SmoothedForceLimits, SmoothedObstacles
from smooth_constraint_control.models.robot_model import RobotModel

from .bound_inputs import ERROR, OK, WARN, BoundInputs, Issue
from .config import ControllerConfig
from .controller import TickResult, WholeBodyController
from .late_state import ClockMismatch, advanced, late_horizon
from .lockstep import LockstepGate, PendingState

LATE = Issue(ERROR, "lockstep", "lockstep: smoothed bounds of this MPC step did not arrive in time; "
                                "answered with what is held")


class ControllerRuntime:
    def __init__(self, robot: RobotModel, config: ControllerConfig):
        self.controller = WholeBodyController(robot, config)
        self.controller.report_active = False    # the node asks for it when it publishes
        cfg = self.controller.config
        bound_ids = list(cfg.force_bound_ids) + list(cfg.coupled_bound_ids)
        self.bounds = BoundInputs(cfg.obstacle_ids, cfg.obstacle_radii, bound_ids)
        self.bounds.configure(cfg)
        self.gate = LockstepGate(cfg.lockstep, cfg.mpc_step, self.uses_obstacles,
                                 self.uses_force_limits, cfg.lockstep_wait_radii)

    @property
    def config(self) -> ControllerConfig:
        return self.controller.config

    @property
    def uses_obstacles(self) -> bool:
        return bool(self.config.obstacle_ids)

    @property
    def uses_force_limits(self) -> bool:
        return self.config.in_contact and bool(self.bounds.force_bound_ids)

    def reconfigure(self, config: ControllerConfig) -> None:
        """A live parameter change (ConfigError if a fixed one differs; nothing applied then)."""
        self.controller.reconfigure(config)
        self.bounds.configure(config)

    # -- inputs ------------------------------------------------------------------------------------
    def set_obstacles(self, s: SmoothedObstacles) -> list[Issue]:
        issues = self.bounds.set_obstacles(s)
        if self.bounds.obstacles is s:
            self.gate.received("obstacles", s.stamp)
        return issues

    def set_radii(self, s: SmoothedForceLimits) -> list[Issue]:
        issues = self.bounds.set_radii(s)
        if self.bounds.radii is s:
            self.gate.received("radii", s.stamp)
        return issues

    def set_force_limits(self, s: SmoothedForceLimits) -> list[Issue]:
        issues = self.bounds.set_force_limits(s)
        if self.bounds.force is s:
            self.gate.received("force", s.stamp)
        return issues

    def receive(self, state: PendingState) -> None:
        """A state to answer (after the gate lets it through)."""
        self.gate.push(state)

    # -- answers -----------------------------------------------------------------------------------
    def answers(self, force: bool = False, now: float | None = None
                ) -> Iterator[tuple[PendingState, TickResult, list[Issue]]]:
        """(state, result, issues) for every state the gate lets through now (``force``: every
        waiting one, answered late with what is held), in arrival order. ``now``: the time of
        the answer in the states' clock (real time): a state older than half a step is answered
        where the arm is by then (late_state, ``late_state_horizon``)."""
        cfg = self.config
        for state, late in self.gate.pop(force):
            issues = list(state.issues) + ([LATE] if late else [])
            if state.bad:
                yield state, self.controller.safe_command(state.bad), issues
                continue
            try:
                h = late_horizon(state.stamp, now, cfg.dt, cfg.late_state_horizon)
            except ClockMismatch as exc:
                h = 0.0
                issues.append(Issue(WARN, "late_state", str(exc)))
            q, qd = state.q, state.qd
            if h > 0.0:
                q, qd = advanced(q, qd, self.controller.qdd_prev, h)
                self.controller.counters.late_states += 1
            result, tick_issues = self.tick(state.stamp + h, q, qd)
            yield state, result, issues + tick_issues

    def tick(self, t: float, q, qd) -> tuple[TickResult, list[Issue]]:
        obstacles, limits, issues = self.bounds.evaluate(t)
        if not self.uses_force_limits:
            issues = [i for i in issues if i.key != "smoothed_force_limits"]
        result = self.controller.tick(t, q, qd, obstacles, limits)
        inside = {oid: d for oid, d in result.min_distance.items() if d < 0.0}
        if inside:   # the (smoothed) sphere overlaps a robot primitive: avoidance cannot hold
            issues.append(Issue(ERROR, "obstacle_inside", "obstacle inside the robot: " + ", ".join(
                f"'{oid}' at signed distance {d * 1000:.1f} mm" for oid, d in inside.items())))
        if result.fallback != "none":
            level = 2 if result.fallback == "safe" else 1
            issues.append(Issue(level, "qp", f"fallback '{result.fallback}': {result.reason or result.status}"))
        return result, issues

    def safe_command(self, reason: str) -> TickResult:
        return self.controller.safe_command(reason)

    @staticmethod
    def level(issues: list[Issue]) -> int:
        return max((i.level for i in issues), default=OK)
