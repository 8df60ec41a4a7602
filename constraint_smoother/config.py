"""Every parameter of the constraint_smoother, declared once (``contract.parameters``).

The node's ROS parameters, ``config/smoother.yaml`` and ``docs/parameters.md`` derive from
:class:`SmootherConfig`. The MPC step T (``mpc_step``), the horizon N_T (``preview_horizon``), the
obstacles and the force bounds are the scenario's (``scenario_file``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from smooth_constraint_control.contract.errors import require
from smooth_constraint_control.contract.parameters import NodeConfig, parameter
from smooth_constraint_control.contract.scenario import (MPC_STEP, PREVIEW_HORIZON,
                                                        horizon_problem, horizon_steps)
from smooth_constraint_control.contract.topics import START_GATE_TEXT, StartGateConfig

from .alternatives import ALTERNATIVES
from .obstacle_mpc import FORMULATIONS
from .solvers.linear_mpc import FORMS
from .solvers.obstacle_qp import SOLVERS

METHODS = ("none", "mpc", "mpc_dynamic") + ALTERNATIVES
FORCE_FORMS = ("banded",) + FORMS


@dataclass(frozen=True)
class SmootherConfig(StartGateConfig, NodeConfig):
    """The constraint_smoother's parameters (the MPCs of eq. 14 and eq. 19-21)."""

    scenario_file: str = parameter("", "scenario whose timing, obstacles and force bounds the "
                                   "smoother takes (a name in config/ or a path); empty = none: "
                                   "they are this node's own parameters")
    method: str = parameter("mpc", "smoothing method: none (the raw bound, the baseline), mpc "
                            "(eq. 14 / 19), mpc_dynamic (eq. 14 / 20-21) or an alternative",
                            choices=METHODS, live=True)
    mpc_step: float = parameter(MPC_STEP, "MPC step T [s]", min=1e-4, max=1.0, scenario="mpc_step")
    preview_horizon: float = parameter(PREVIEW_HORIZON, "preview horizon N_T [s] (a multiple "
                                       "of T)", min=0.04, max=10.0, scenario="preview_horizon")
    alpha: float = parameter(1e5, "obstacle tracking weight alpha (eq. 19)", min=1e-12, max=1e12,
                             live=True)
    beta: float = parameter(1.0, "obstacle jerk weight beta (eq. 19)", min=1e-12, max=1e12,
                            live=True)
    gamma: float = parameter(0.1, "force-limit rate weight gamma [s^2] (eq. 14)", min=1e-12,
                             max=1e12, live=True)
    lambda_: float = parameter(0.01, "regulation term lambda of the dynamic weights (eq. 21) [m]",
                               min=1e-12, max=1e3, live=True)
    force_bound_ids: tuple = parameter([""], "ids of the force bounds to smooth; [''] = none",
                                       none=True, scenario="force_bound_ids")
    coupling_matrix: tuple = parameter([0.0], "coupling rows C (flattened, row-major): C f_bar <= "
                                       "0; all-zero rows are ignored", min=-1e6, max=1e6, live=True)
    coupling_shape: tuple = parameter([1, 1], "shape [rows, cols] of coupling_matrix; cols = "
                                      "number of force ids", min=0, max=1000, live=True)
    obstacle_ids: tuple = parameter([""], "ids of the obstacles to smooth; [''] = none", none=True,
                                    scenario="obstacle_ids")
    obstacle_radii: tuple = parameter([0.0], "sphere radius per obstacle id [m]", none=True,
                                      min=0.0, max=10.0, scenario="obstacle_radii")
    obstacle_sides: tuple = parameter([-1, -1, 1], "the robot's side (-1/+1) along x, y, z "
                                      "(per_axis formulation, eq. 19): 3 values for every obstacle, "
                                      "or 3 per obstacle id", min=-1, max=1, live=True)
    obstacle_formulation: str = parameter("per_axis", "per_axis (paper eq. 19) or sphere (3-D, "
                                          "publishes radii)", choices=FORMULATIONS, live=True)
    overshoot_cap: bool = parameter(True, "per_axis formulation: cap the smoothed centre at the "
                                    "most robot-side raw centre of the preview (no overshoot "
                                    "toward the robot; false = the paper's eq. 19 alone)",
                                    live=True)
    radius_rate_weight: float = parameter(0.1, "sphere formulation: weight of the radius rate "
                                          "[s^2]", min=1e-12, max=1e12, live=True)
    margin: float = parameter(0.0, "extra tightening of the force bounds in the QP [N] (the "
                              "committed step is made exact anyway)", min=0.0, max=1e-2, live=True)
    force_form: str = parameter("banded", "form of the force-limit MPC: banded (box QP, banded "
                                "active set), sparse or condensed (OSQP); benchmarks/smoother_tick.py",
                                choices=FORCE_FORMS, live=True)
    obstacle_solver: str = parameter("banded", "QP solver of the per-axis obstacle MPC "
                                     "(solvers/obstacle_qp.py)", choices=SOLVERS, live=True)
    free_running: bool = parameter(False, "step on a sim-time timer every T instead of once per "
                                   "preview (real-time mode)")
    thread_priority: int = parameter(1, "free_running: SCHED_FIFO priority (1-99) of the node's "
                                     "thread and its middleware threads while it spins, below "
                                     "the sim's (50, 49): its MPC steps are not held back by the "
                                     "controller's and the recorder's processes on a shared core; "
                                     "not permitted or one CPU only: a warning and the default "
                                     "scheduler; 0 = the default scheduler", min=0, max=99)
    future_tolerance: float = parameter(0.01, "a preview stamped later than sim time by more is "
                                        "refused [s] (one MPC step: in lockstep /clock and the "
                                        "preview of a step may arrive in either order)",
                                        min=0.0, max=1.0, live=True)
    future_hold: float = parameter(0.1, "free_running: a preview stamped ahead of sim time by "
                                   "more than future_tolerance but at most this is held and "
                                   "taken when sim time reaches it, farther ahead refused [s] "
                                   "(the node's /clock can lag the sim's previews after a "
                                   "stretch without a CPU)", min=0.0, max=1.0, live=True)
    max_preview_points: int = parameter(1000, "a preview with more points is refused (each "
                                        "breakpoint is a point; the scenarios send 1-4)",
                                        min=1, max=1_000_000, live=True)
    max_preview_bytes: int = parameter(1_000_000, "a preview message larger than this is refused "
                                       "before it is decoded [bytes]", min=1000,
                                       max=1_000_000_000, live=True)
    max_force_limit: float = parameter(1e4, "a force-limit preview with a value above this is "
                                       "refused [N]", min=0.0, max=1e9, live=True)
    max_obstacle_distance: float = parameter(100.0, "an obstacle preview with a centre farther "
                                             "from the robot's base is refused [m]", min=0.0,
                                             max=1e6, live=True)
    diagnostics_every: int = parameter(10, "publish /constraint_smoother/diagnostics every N MPC "
                                       "steps (and on each refusal or event)", min=1,
                                       max=100_000, live=True)
    start_gate: tuple = parameter([""], START_GATE_TEXT.format(what="answer", topics="a smoothed "
                                                                "topic"), none=True)

    @property
    def horizon_steps(self) -> int:
        """N = N_T / T, the number of MPC steps in the preview horizon."""
        return horizon_steps(self.preview_horizon, self.mpc_step)

    @cached_property
    def coupling(self) -> np.ndarray | None:
        """C of the coupled bounds C f̄ ≤ 0 (its all-zero rows dropped), None without one."""
        rows, cols = self.coupling_shape
        C = np.asarray(self.coupling_matrix, float).reshape(rows, cols)
        C = C[np.any(C != 0, axis=1)]
        return C if C.shape[0] else None

    def sides(self, k: int) -> tuple[float, float, float]:
        """The robot's side along x, y, z of obstacle k."""
        s = self.obstacle_sides
        return tuple(float(x) for x in (s[3 * k:3 * k + 3] if len(s) > 3 else s))

    def check(self) -> None:
        self.check_start_gate()
        problem = horizon_problem(self.preview_horizon, self.mpc_step)
        require(not problem, f"preview_horizon {problem}")
        require(len(self.coupling_shape) == 2, f"coupling_shape must be [rows, cols], got "
                                            f"{list(self.coupling_shape)}")
        rows, cols = self.coupling_shape
        require(rows * cols == len(self.coupling_matrix),
             f"coupling_matrix has {len(self.coupling_matrix)} values for shape {[rows, cols]}")
        if self.coupling is not None:
            require(self.coupling.shape[1] == len(self.force_bound_ids),
                 f"coupling_matrix has {self.coupling.shape[1]} columns for "
                 f"{len(self.force_bound_ids)} force bound ids")
        n = len(self.obstacle_ids)
        require(len(self.obstacle_radii) == n, f"obstacle_radii needs one radius per obstacle id "
                                            f"({n} ids, {len(self.obstacle_radii)} radii)")
        require(len(set(self.obstacle_ids)) == n and all(self.obstacle_ids),
             "obstacle ids must be distinct and not empty")
        require(len(self.obstacle_sides) in (3, 3 * n),
             "obstacle_sides needs 3 values (x, y, z side: -1 or +1), or 3 per obstacle id")
        require(all(s in (-1, 1) for s in self.obstacle_sides), "obstacle_sides must be -1 or +1")
