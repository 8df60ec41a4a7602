"""The closed loop in one process, without ROS: sim_bridge's world, constraint_smoother's core and
whole_body_controller's runtime joined directly (fast sweeps, tests, ``--in-process``).

It follows the lockstep protocol of the ROS system step for step (docs/lockstep_protocol.md) and
gives every value that crosses a topic over ROS to its consumer as the subscriber would receive it
(``bound_msgs.as_received``: stamps rounded to nanoseconds, breakpoints as durations -- equal bit
for bit to ``from_msg(to_msg(value))``, test_bound_msgs checks it, without building the 151-point
messages), so the run over ROS and this run compute the same torques (the system test checks
max |Δτ| ≤ 1e-9):

  step k, t_k = k·dt:  if k is an MPC step: previews(t_k) → smoother → smoothed bounds(t_k) →
  controller inputs;  the state (t_k, q_k, q̇_k) through the controller's lockstep gate (the
  node's, :mod:`whole_body_controller.lockstep`) → τ_k;  world.step(τ_k).

The cores are built from the same parameters as the nodes' (``run_config``), each node's core
config made by ``from_parameters`` exactly as the node makes it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from constraint_smoother.smoother import ConstraintSmoother
from sim_bridge.world import SimWorld, WorldSettings
from smooth_constraint_control.contract import bound_msgs as bm
from smooth_constraint_control.contract.scenario import Scenario
from smooth_constraint_control.models.obstacle_distance import RobotObstacleDistance
from smooth_constraint_control.models.robot_model import scenario_robot_model
from whole_body_controller.lockstep import PendingState
from whole_body_controller.runtime import ControllerRuntime

from .run_config import node_configs, node_parameters, scenario_for_run


@dataclass
class LoopRecord:
    """Per-step time series of one run (arrays of length K = number of steps)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray              # commanded torque of step k (what the controller published)
    contact_force: np.ndarray    # (K, 3) measured wrench force on the robot (world), over step k-1
    f_max: np.ndarray            # (K, nb) raw force limits in force at t_k
    f_bar: np.ndarray            # (K, nb) smoothed force limits evaluated at t_k
    obstacles: np.ndarray        # (K, no, 3) real obstacle centres at t_k
    obstacles_smoothed: np.ndarray  # (K, no, 3) smoothed centres evaluated at t_k
    radii_smoothed: np.ndarray   # (K, no) smoothed radii at t_k (the raw radius if none published)
    task_error: np.ndarray       # (K, m) controller task error
    controller_status: list
    controller_fallback: list
    controller_solve_time: np.ndarray
    controller_slack: np.ndarray
    smoother_solve_time: np.ndarray   # one per MPC step
    smoother_events: list = field(default_factory=list)
    meta: dict = field(default_factory=dict)
    #: (metric, raw radii) for :attr:`distance`; None: no obstacle
    _metric: tuple | None = field(default=None, repr=False, compare=False)
    _distance: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def distance(self) -> np.ndarray:
        """(K,) min signed distance robot – real obstacles [m] (inf if none), from q and the
        real centres of each step (models.obstacle_distance, as the study's analysis does for a
        bag): computed on first use, after the loop, not in it (≈ 100 µs a step)."""
        if self._distance is None:
            if self._metric is None:
                self._distance = np.full(len(self.t), np.inf)
            else:
                metric, radii = self._metric
                self._distance = np.array([metric.closest(q, c, radii)
                                           for q, c in zip(self.q, self.obstacles)])
        return self._distance

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {k: v for k, v in self.__dict__.items()
                  if isinstance(v, np.ndarray) and not k.startswith("_")}
        np.savez_compressed(path, **arrays, distance=self.distance,
                            controller_status=np.array(self.controller_status),
                            controller_fallback=np.array(self.controller_fallback))
        return path




def build_cores(scenario: Scenario, configs: dict[str, Any]):
    """(world, smoother, controller runtime) for a scenario and the nodes' core configs."""
    sim = configs["sim_bridge"]
    robot = scenario_robot_model(sim.robot_spec(), str(scenario.path))
    world = SimWorld(scenario, robot, WorldSettings(joint_damping=sim.joint_damping,
                                                    joint_friction=sim.joint_friction,
                                                    hold_damping=sim.hold_damping))
    smoother = ConstraintSmoother(configs["constraint_smoother"])
    ctrl = configs["whole_body_controller"]
    runtime = ControllerRuntime(scenario_robot_model(ctrl.robot_spec(), str(scenario.path)),
                                ctrl)
    return world, smoother, runtime


class _Smoothed:
    """The smoothed bounds the controller holds, as it received them (for the record)."""

    force = obstacles = radii = None


def _mpc_step(k: int, t: float, scenario: Scenario, player, smoother: ConstraintSmoother,
              runtime: ControllerRuntime, held: _Smoothed, rec: dict) -> None:
    """The previews of step k into the smoother, its outputs into the controller (as received)."""
    fp = bm.as_received(player.force_preview(k))
    op = bm.as_received(player.obstacle_preview(k))
    t0 = time.perf_counter()
    sf = so = None
    if scenario.force_limits:
        smoother.set_force_preview(fp, now=t)
        sf = smoother.step_force(t)
    if scenario.obstacles:
        smoother.set_obstacle_preview(op, now=t)
        so = smoother.step_obstacles(t)
    rec["smoother_solve_time"].append(time.perf_counter() - t0)
    rec["smoother_events"].extend(f"t={t:.3f}: {e}" for e in smoother.pop_events())
    if sf is not None:
        held.force = bm.as_received(sf)
        runtime.set_force_limits(held.force)
    if so is not None:
        radii = bm.radii_as_received(so)
        if radii is not None:
            held.radii = radii
            runtime.set_radii(held.radii)
        held.obstacles = bm.as_received(so)
        runtime.set_obstacles(held.obstacles)


def _answer(runtime: ControllerRuntime, t: float, q, qd):
    """The controller's answer to the state at t, through its lockstep gate (which the MPC step
    just before always opens: the in-process order is the lockstep order)."""
    runtime.receive(PendingState(t, q, qd, time.monotonic()))
    answers = list(runtime.answers())
    if len(answers) != 1:
        raise RuntimeError(f"t = {t:.3f}: the lockstep gate held the state back")
    return answers[0][1]


def _record(rec: dict, k: int, t: float, q, qd, result, world, player, held: _Smoothed,
            radii_raw, n_force: int) -> None:
    rec["t"].append(t)
    rec["q"].append(q)
    rec["qd"].append(qd)
    rec["tau"].append(np.asarray(result.tau, float).copy())
    rec["contact_force"].append(np.asarray(world.contact_wrench().force, float).copy())
    rec["f_max"].append(player.force_limits(k))
    rec["f_bar"].append(held.force.at(t)[0] if held.force is not None else np.full(n_force, np.nan))
    real = player.obstacle_positions(k)
    rec["obstacles"].append(real)
    if held.obstacles is not None:
        rec["obstacles_smoothed"].append(held.obstacles.at(t)[0])
        rec["radii_smoothed"].append(held.radii.at(t)[0] if held.radii is not None
                                     else held.obstacles.radius_at(t, radii_raw)[0])
    else:
        rec["obstacles_smoothed"].append(np.full_like(real, np.nan))
        rec["radii_smoothed"].append(np.full(len(radii_raw), np.nan))
    err = result.task_error if result.task_error is not None else np.full(6, np.nan)
    rec["task_error"].append(np.asarray(err, float))
    rec["controller_status"].append(result.status)
    rec["controller_fallback"].append(result.fallback)
    rec["controller_solve_time"].append(result.solve_time)
    rec["controller_slack"].append(result.slack_max)


def run_in_process(scenario_file: str | Path | Scenario, *, method: str | None = None,
                   sets: dict[str, dict[str, Any]] | None = None, progress: bool = False,
                   duration: float | None = None) -> LoopRecord:
    """Run a scenario in one process; same parameters as the launcher's
    (``duration`` replaces the scenario's run length, as the run's ``--duration`` does)."""
    scenario = scenario_for_run(scenario_file, duration)
    configs = node_configs(scenario, sets, method, duration=duration)
    world, smoother, runtime = build_cores(scenario, configs)
    player = world.player
    metric_distance = RobotObstacleDistance(world.robot) if scenario.obstacles else None
    radii_raw = np.array(scenario.obstacle_radii)
    bar = tqdm(total=scenario.n_steps, unit="step", desc=f"{scenario.name} (in-process)") \
        if progress else None
    rec: dict[str, list] = {k: [] for k in LoopRecord.__dataclass_fields__
                            if k != "meta" and not k.startswith("_")}
    held = _Smoothed()
    for k in range(scenario.n_steps):
        t = bm.stamp_as_sent(player.time(k))
        if player.is_mpc_step(k):
            _mpc_step(k, t, scenario, player, smoother, runtime, held, rec)
        q, qd = world.q, world.qd
        result = _answer(runtime, t, q, qd)
        _record(rec, k, t, q, qd, result, world, player, held, radii_raw,
                len(scenario.force_limits))
        world.step(result.tau)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    arrays = {k: (np.array(v) if k not in ("controller_status", "controller_fallback",
                                            "smoother_events") else v) for k, v in rec.items()}
    meta = {"scenario": scenario.name, "scenario_file": str(scenario.path), "dt": scenario.dt,
            "method": configs["constraint_smoother"].method,
            "parameters": node_parameters(scenario, sets, method, duration=duration),
            "task_mode": runtime.config.task_mode, "rejected": world.rejected,
            "hold_steps": world.hold_steps}
    return LoopRecord(**arrays, meta=meta,
                      _metric=(metric_distance, radii_raw) if metric_distance else None)
