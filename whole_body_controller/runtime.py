"""The controller with its bound inputs: what the node runs, and what an in-process loop runs.

:class:`ControllerRuntime` = :class:`~.controller.WholeBodyController` + :class:`~.bound_inputs.BoundInputs`:
feed it the smoothed bounds as they arrive (core values of ``smooth_constraint_control.contract.bounds``),
call :meth:`tick` with each state; it evaluates the bounds at the state's time and returns the
tick result and the issues (stale/missing bounds, bad input). The node only converts messages
and calls this, so a loop run in one process and the same loop over ROS give the same numbers.
"""

from __future__ import annotations

from dataclasses import fields

from smooth_constraint_control.contract.bounds import SmoothedForceLimits, SmoothedObstacles
from smooth_constraint_control.models.robot_model import RobotModel

from .bound_inputs import OK, BoundInputs, Issue
from .controller import ControllerConfig, TickResult, WholeBodyController


def config_from_mapping(values: dict) -> ControllerConfig:
    """A ControllerConfig from a parameter mapping (unknown keys ignored, lists copied)."""
    names = {f.name for f in fields(ControllerConfig)}
    kwargs = {k: (list(v) if isinstance(v, (list, tuple)) else v) for k, v in values.items()
              if k in names}
    return ControllerConfig(**kwargs)


class ControllerRuntime:
    def __init__(self, robot: RobotModel, config: ControllerConfig, bound_timeout: float = 0.1,
                 future_tolerance: float = 0.05, stale_inflation: float = 0.05):
        self.controller = WholeBodyController(robot, config)
        self.controller.report_active = False    # the node asks for it when it publishes
        cfg = self.controller.config
        bound_ids = list(cfg.force_bound_ids) + list(cfg.coupled_bound_ids)
        self.bounds = BoundInputs(cfg.obstacle_ids, cfg.obstacle_radii, bound_ids, bound_timeout,
                                  future_tolerance, stale_inflation)

    @property
    def config(self) -> ControllerConfig:
        return self.controller.config

    @property
    def uses_obstacles(self) -> bool:
        return bool(self.config.obstacle_ids)

    @property
    def uses_force_limits(self) -> bool:
        return self.config.in_contact and bool(self.bounds.force_bound_ids)

    def set_obstacles(self, s: SmoothedObstacles) -> list[Issue]:
        return self.bounds.set_obstacles(s)

    def set_radii(self, s: SmoothedForceLimits) -> list[Issue]:
        return self.bounds.set_radii(s)

    def set_force_limits(self, s: SmoothedForceLimits) -> list[Issue]:
        return self.bounds.set_force_limits(s)

    def tick(self, t: float, q, qd) -> tuple[TickResult, list[Issue]]:
        obstacles, limits, issues = self.bounds.evaluate(t)
        if not self.uses_force_limits:
            issues = [i for i in issues if i.key != "smoothed_force_limits"]
        result = self.controller.tick(t, q, qd, obstacles, limits)
        if result.fallback != "none":
            level = 2 if result.fallback == "safe" else 1
            issues.append(Issue(level, "qp", f"fallback '{result.fallback}': {result.reason or result.status}"))
        return result, issues

    def safe_command(self, reason: str) -> TickResult:
        return self.controller.safe_command(reason)

    @staticmethod
    def level(issues: list[Issue]) -> int:
        return max((i.level for i in issues), default=OK)


# -- from node parameters (the node and the in-process loop build the runtime the same way) ------
_NODE_ONLY = {"robot_description_file", "lockstep", "lockstep_wait_radii", "mpc_step",
              "lockstep_timeout", "bound_timeout", "future_tolerance", "stale_inflation",
              "diagnostics_every", "log_throttle"}


def core_config(values: dict):
    """ControllerConfig from the parameter values (placeholders [0.0] / [''] mean 'none')."""
    v = dict(values)
    if len(v["sinusoid_centre"]) != 3:
        v["sinusoid_centre"] = []
    oids, radii = list(v["obstacle_ids"]), list(v["obstacle_radii"])
    if len(oids) == len(radii):  # [""] = no obstacle (a ROS parameter cannot be an empty list)
        v["obstacle_radii"] = [r for i, r in zip(oids, radii) if i]
        v["obstacle_ids"] = [i for i in oids if i]
    ids = [i for i in v["coupled_bound_ids"] if i]
    v["coupled_bound_ids"] = ids
    v["coupled_bound_matrix"] = list(v["coupled_bound_matrix"]) if ids else []
    return config_from_mapping({k: x for k, x in v.items() if k not in _NODE_ONLY})


def runtime_from_parameters(robot: RobotModel, values: dict) -> "ControllerRuntime":
    """The runtime the node builds from its parameter values (config/controller.yaml keys)."""
    return ControllerRuntime(robot, core_config(values), values["bound_timeout"],
                             values["future_tolerance"], values["stale_inflation"])
