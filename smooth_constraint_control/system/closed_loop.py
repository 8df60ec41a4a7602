"""The closed loop in one process, without ROS: sim_bridge's world, constraint_smoother's core and
whole_body_controller's runtime joined directly (fast sweeps, tests, ``--in-process``).

It follows the lockstep protocol of the ROS system step for step (docs/lockstep_protocol.md) and
gives every value that crosses a topic over ROS to its consumer as the subscriber would receive it
(``bound_msgs.as_received``: stamps rounded to nanoseconds, breakpoints as durations -- equal bit
for bit to ``from_msg(to_msg(value))``, test_bound_msgs checks it, without building the 151-point
messages), so the run over ROS and this run compute the same torques (the system test checks
max |Δτ| ≤ 1e-9):

  step k, t_k = k·dt:  if k is an MPC step: previews(t_k) → smoother → smoothed bounds(t_k) →
  controller inputs;  controller.tick(t_k, q_k, q̇_k) → τ_k;  world.step(τ_k).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from smooth_constraint_control.contract import bound_msgs as bm
from smooth_constraint_control.models.obstacle_distance import RobotObstacleDistance
from smooth_constraint_control.models.robot_model import load_robot_model
from .run_config import node_parameters, scenario_for_run
from smooth_constraint_control.contract.scenario import Scenario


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
    distance: np.ndarray         # (K,) min signed distance robot – real obstacles [m] (inf if none)
    task_error: np.ndarray       # (K, m) controller task error
    controller_status: list
    controller_fallback: list
    controller_solve_time: np.ndarray
    controller_slack: np.ndarray
    smoother_solve_time: np.ndarray   # one per MPC step
    smoother_events: list = field(default_factory=list)
    meta: dict = field(default_factory=dict)

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {k: v for k, v in self.__dict__.items() if isinstance(v, np.ndarray)}
        np.savez_compressed(path, **arrays,
                            controller_status=np.array(self.controller_status),
                            controller_fallback=np.array(self.controller_fallback))
        return path


def _exact_time(t: float) -> float:
    return bm.time_from_msg(bm.time_to_msg(t))


def build_cores(scenario: Scenario, params: dict[str, dict[str, Any]]):
    """(world, smoother, controller runtime) for a scenario and the nodes' parameters."""
    from constraint_smoother.smoother import ConstraintSmoother, config_from_parameters as smoother_config
    from sim_bridge.world import SimWorld, WorldSettings
    from whole_body_controller.runtime import runtime_from_parameters

    sim_p = params["sim_bridge"]
    robot = load_robot_model(sim_p["robot_description_file"] or None, required_frames=["tool_tip"])
    world = SimWorld(scenario, robot, WorldSettings(joint_damping=sim_p["joint_damping"],
                                                    joint_friction=sim_p["joint_friction"],
                                                    hold_damping=sim_p["hold_damping"]))
    smoother = ConstraintSmoother(smoother_config(params["constraint_smoother"]))
    ctrl_p = params["whole_body_controller"]
    ctrl_robot = load_robot_model(ctrl_p["robot_description_file"] or None)
    runtime = runtime_from_parameters(ctrl_robot, ctrl_p)
    return world, smoother, runtime


def run_in_process(scenario_file: str | Path, *, method: str | None = None,
                   sets: dict[str, dict[str, Any]] | None = None, progress: bool = False,
                   duration: float | None = None) -> LoopRecord:
    """Run a scenario in one process; same parameters as ``smooth_constraint_control.system.run``
    (``duration`` replaces the scenario's run length, as the run's ``--duration`` does)."""
    scenario = scenario_for_run(scenario_file, duration)
    params = node_parameters(scenario, sets, method, duration=duration)
    world, smoother, runtime = build_cores(scenario, params)
    player = world.player
    n_steps = scenario.n_steps
    metric_distance = RobotObstacleDistance(world.robot) if scenario.obstacles else None
    radii_raw = np.array(scenario.obstacle_radii)
    ctrl_cfg = runtime.config
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=n_steps, unit="step", desc=f"{scenario.name} (in-process)")
    rec: dict[str, list] = {k: [] for k in LoopRecord.__dataclass_fields__ if k not in ("meta",)}
    smoothed_force = smoothed_obs = smoothed_radii = None
    for k in range(n_steps):
        t = _exact_time(player.time(k))
        if player.is_mpc_step(k):
            fp = bm.as_received(player.force_preview(k))
            op = bm.as_received(player.obstacle_preview(k))
            t0 = time.perf_counter()
            if scenario.force_limits:
                smoother.set_force_preview(fp, now=t)
                sf = smoother.step_force(t)
            else:
                sf = None
            if scenario.obstacles:
                smoother.set_obstacle_preview(op, now=t)
                so = smoother.step_obstacles(t)
            else:
                so = None
            rec["smoother_solve_time"].append(time.perf_counter() - t0)
            rec["smoother_events"].extend(f"t={t:.3f}: {e}" for e in smoother.pop_events())
            if sf is not None:
                smoothed_force = bm.as_received(sf)
                runtime.set_force_limits(smoothed_force)
            if so is not None:
                radii = bm.radii_as_received(so)
                if radii is not None:
                    smoothed_radii = radii
                    runtime.set_radii(smoothed_radii)
                smoothed_obs = bm.as_received(so)
                runtime.set_obstacles(smoothed_obs)
        q, qd = world.q, world.qd
        result, _issues = runtime.tick(t, q, qd)
        wrench = world.contact_wrench()
        rec["t"].append(t)
        rec["q"].append(q)
        rec["qd"].append(qd)
        rec["tau"].append(np.asarray(result.tau, float).copy())
        rec["contact_force"].append(np.asarray(wrench.force, float).copy())
        rec["f_max"].append(player.force_limits(k))
        rec["f_bar"].append(smoothed_force.at(t)[0] if smoothed_force is not None
                            else np.full(len(scenario.force_limits), np.nan))
        real = player.obstacle_positions(k)
        rec["obstacles"].append(real)
        if smoothed_obs is not None:
            rec["obstacles_smoothed"].append(smoothed_obs.at(t)[0])
            rec["radii_smoothed"].append(smoothed_radii.at(t)[0] if smoothed_radii is not None
                                         else smoothed_obs.radius_at(t, radii_raw)[0])
        else:
            rec["obstacles_smoothed"].append(np.full_like(real, np.nan))
            rec["radii_smoothed"].append(np.full(len(radii_raw), np.nan))
        rec["distance"].append(metric_distance.closest(q, real, radii_raw) if metric_distance
                               else np.inf)
        err = result.task_error if result.task_error is not None else np.full(6, np.nan)
        rec["task_error"].append(np.asarray(err, float))
        rec["controller_status"].append(result.status)
        rec["controller_fallback"].append(result.fallback)
        rec["controller_solve_time"].append(result.solve_time)
        rec["controller_slack"].append(result.slack_max)
        world.step(result.tau)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    arrays = {k: (np.array(v) if k not in ("controller_status", "controller_fallback",
                                            "smoother_events") else v) for k, v in rec.items()}
    meta = {"scenario": scenario.name, "scenario_file": str(scenario.path), "dt": scenario.dt,
            "method": params["constraint_smoother"].get("method"), "parameters": params,
            "task_mode": ctrl_cfg.task_mode, "rejected": world.rejected, "hold_steps": world.hold_steps}
    return LoopRecord(**arrays, meta=meta)
