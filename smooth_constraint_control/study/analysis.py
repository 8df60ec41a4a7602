"""Per-run analysis of the main job: the series of a finished run, its geometry and its metrics.

Per run, over the metrics window t ≥ :data:`T_START` (DESIGN.md, "Metrics"; :mod:`.metrics`):
max |τ| and max |τ̇| (first difference of the commanded torque / dt), overall and per joint;
max |τ − g(q)| (Pinocchio's generalized gravity at the recorded q), overall and per joint; how far
the smoothed bound stays from the raw one (mean, max); the
minimum signed distance between the robot's collision primitives and the *real* obstacle
(:class:`~smooth_constraint_control.models.obstacle_distance.RobotObstacleDistance` on the
recorded joint positions and the recorded raw obstacle positions); the maximum measured normal
contact force above the original f_max (the force measured at t_k acted during step k-1, so it is
compared with the f_max in force during that step); the RMS task tracking error (E2:
‖x_tool(q_k) − x^ref(t_k)‖ with the sinusoid of the controller's parameters; E1: the tangential
part of x_tool(q_k) − x_tool(q_0), the held position); QP failures, slack and safe commands;
lockstep misses; controller and smoother solve times (median, p99).
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from smooth_constraint_control.models.obstacle_distance import RobotObstacleDistance
from smooth_constraint_control.models.robot_model import shared_robot_model
from smooth_constraint_control.qp_support import fixed_order as fo
from smooth_constraint_control.system.closed_loop import run_in_process
from smooth_constraint_control.system.run_config import node_parameters, scenario_for_run
from whole_body_controller.references import SinusoidReference
from whole_body_controller.config import ControllerConfig

from . import metrics as M
from .layout import quiet_worker
from .series import RunSeries, from_bag, from_record

T_START = 1.0                 # metrics window start [s] (DESIGN.md)
TAU_DOT_YARDSTICK = 1000.0    # [N m/s] per joint: torque-rate limit of a current torque-controlled arm

@dataclass
class RunAnalysis:
    """One run: its record, series, per-tick geometry and metrics."""

    key: str
    record: Any                   # experiments.RunRecord
    series: RunSeries | None
    tool: np.ndarray | None = None       # (K, 3) tool frame position [m]
    reference: np.ndarray | None = None  # (K, 3) tracked / held position [m]
    distance: np.ndarray | None = None   # (K,) min signed distance to the real obstacles [m]
    metrics: dict = field(default_factory=dict)
    error: str = ""

    @property
    def row(self):
        return self.record.row


def scenario_and_params(record):
    """(scenario, {node: parameters}) of a run record, as the run had them."""
    row = record.row
    scenario = scenario_for_run(row.scenario, record.duration)
    params = node_parameters(scenario, row.sets, row.method, duration=record.duration)
    return scenario, params


def load_series(record, root: Path) -> RunSeries:
    """The run's series: the in-process .npz, or from the bag (cached next to the results)."""
    data = root / record.data
    if record.mode == "in-process":
        return RunSeries.load(data)
    cache = root / "series" / f"{record.key}.npz"
    if cache.exists() and cache.stat().st_mtime >= (data / "metadata.yaml").stat().st_mtime:
        return RunSeries.load(cache)
    scenario, _ = scenario_and_params(record)
    series = from_bag(data, scenario)
    series.save(cache)
    return series


def task_geometry(series: RunSeries, params: dict, scenario) -> tuple[np.ndarray, np.ndarray]:
    """(tool positions, reference positions), each (K, 3): the reference is the E2 sinusoid
    x^ref(t) = c + A sin(2π f t) e, or the E1 hold at the tool position of q_0."""
    cfg = ControllerConfig.from_parameters(params["whole_body_controller"])
    robot = run_robot(params)
    data = robot.model.createData()
    fid = robot.frame_id(robot.task_frame(cfg.task_frame))

    def tool(q):
        pin.framesForwardKinematics(robot.model, data, np.asarray(q, float))
        return data.oMf[fid].translation.copy()

    x = np.array([tool(q) for q in series.q])
    x0 = tool(scenario.q0)
    if cfg.in_contact:
        ref = np.tile(x0, (len(x), 1))
    else:
        centre = np.asarray(cfg.sinusoid_centre, float) if len(cfg.sinusoid_centre) else x0
        s = SinusoidReference(centre, cfg.sinusoid_amplitude, cfg.sinusoid_frequency,
                              np.asarray(cfg.sinusoid_axis, float), np.eye(3))
        ref = np.array([s.at(t).position for t in series.t])
    return x, ref


def tracking_error(x: np.ndarray, ref: np.ndarray, params: dict) -> np.ndarray:
    """(K, 3) task position error; in force mode its tangential part (the normal is the force task)."""
    cfg = ControllerConfig.from_parameters(params["whole_body_controller"])
    e = x - ref
    if cfg.in_contact:
        n = np.asarray(cfg.contact_normals[:3], float)
        n = n / fo.norm(n)
        e = e - np.outer(fo.matmul(e, n), n)
    return e


def run_robot(params: dict):
    """The robot of a run (its controller's parameters: the scenario's robot), loaded once per
    process for each description."""
    spec = ControllerConfig.from_parameters(params["whole_body_controller"]).robot_spec()
    return shared_robot_model(spec, "the run's robot")


def obstacle_distance(series: RunSeries, scenario, params: dict,
                      t_start: float = T_START) -> np.ndarray | None:
    """(K,) min signed distance robot – real obstacles [m] (NaN before ``t_start``), on the
    run's own robot."""
    if not series.obstacle_ids:
        return None
    geo = RobotObstacleDistance(run_robot(params))
    radii = np.array(scenario.obstacle_radii, float)
    out = np.full(len(series.t), np.nan)
    for k in np.flatnonzero(series.t >= t_start - 1e-12):
        out[k] = geo.closest(series.q[k], series.obstacles[k], radii)
    return out


#: every how many steps :func:`nearest_distances` computes the distance before it bounds the rest
NEAREST_STRIDE = 8


def _reach(robot) -> float:
    """An upper bound, over every configuration, on the distance of any collision point from any
    joint axis (so a joint motion Δq moves no point farther than this × Σ|Δq_j|): twice the
    chain's length (the joints' placement offsets) plus the farthest geometry from its joint
    (placement + bounding sphere); at least 1 (a prismatic joint moves points by |Δq|)."""
    chain = sum(float(np.linalg.norm(robot.model.jointPlacements[j].translation))
                for j in range(1, robot.model.njoints))
    far = 0.0
    for g in robot.collision_model.geometryObjects:
        g.geometry.computeLocalAABB()
        far = max(far, float(np.linalg.norm(g.placement.translation)
                             + np.linalg.norm(g.geometry.aabb_center) + g.geometry.aabb_radius))
    return max(2.0 * chain + far, 1.0)


def nearest_distances(series: RunSeries, scenario, params: dict,
                      t_start: float = T_START) -> np.ndarray | None:
    """(K,) as :func:`obstacle_distance`, exact (the same computation) at every step of the window
    that can hold its minimum and +inf at the others (NaN before ``t_start``): the distance is
    computed every :data:`NEAREST_STRIDE` steps, and at a step between only if its lower bound
    from the computed neighbours is below their minimum. The bound: the signed distance moves by
    at most :func:`_reach` · Σ|Δq_j| + |Δc| between two steps (Δc: the obstacle's own move,
    jumps included). For the study, which needs only the minimum."""
    if not series.obstacle_ids:
        return None
    robot = run_robot(params)
    geo = RobotObstacleDistance(robot)
    radii = np.array(scenario.obstacle_radii, float)
    out = np.full(len(series.t), np.nan)
    idx = np.flatnonzero(series.t >= t_start - 1e-12)
    if not idx.size:
        return out
    q, c = series.q[idx], series.obstacles[idx]
    step = (_reach(robot) * np.abs(np.diff(q, axis=0)).sum(axis=1)
            + np.linalg.norm(np.diff(c, axis=0), axis=-1).max(axis=-1))
    travel = np.concatenate([[0.0], np.cumsum(step)])
    d = np.full(len(idx), np.nan)
    coarse = np.unique(np.r_[np.arange(0, len(idx), NEAREST_STRIDE), len(idx) - 1])
    for k in coarse:
        d[k] = geo.closest(q[k], c[k], radii)
    at = np.arange(len(idx))
    before = coarse[np.searchsorted(coarse, at, side="right") - 1]
    after = coarse[np.searchsorted(coarse, at, side="left")]
    bound = np.maximum(d[before] - (travel - travel[before]), d[after] - (travel[after] - travel))
    best = float(d[coarse].min())
    for k in np.flatnonzero(np.isnan(d) & (bound < best)):
        d[k] = geo.closest(q[k], c[k], radii)
    out[idx] = np.where(np.isnan(d), np.inf, d)
    return out


def gravity_torques(series: RunSeries, params: dict) -> np.ndarray:
    """(K, n) g(q_k): the gravity torques of the recorded poses (Pinocchio, the controller's model)."""
    robot = run_robot(params)
    data = robot.model.createData()
    return np.array([pin.computeGeneralizedGravity(robot.model, data, np.asarray(q, float)).copy()
                     for q in series.q])


def bound_gaps(series: RunSeries, scenario) -> dict:
    """How far the smoothed bound stays from the raw one over the window: ``obstacle_gap_mean``,
    ``obstacle_gap_max`` [m] (:func:`.metrics.obstacle_gap`) and ``force_gap_mean``,
    ``force_gap_max`` [N] (f_max − f̄); None where the run has no such bound."""
    out = {f"{kind}_gap_{s}": None for kind in ("obstacle", "force") for s in ("mean", "max")}
    if series.obstacle_ids:
        gap = M.obstacle_gap(series.obstacles, series.obstacles_smoothed,
                             np.array(scenario.obstacle_radii, float), series.radii_smoothed)
        out.update({f"obstacle_gap_{s}": v for s, v in M.bound_gap(series.t, gap).items()})
    if series.f_max.shape[1]:
        out.update({f"force_gap_{s}": v
                    for s, v in M.bound_gap(series.t, series.f_max - series.f_bar).items()})
    return out


def normal_force(series: RunSeries, params: dict) -> np.ndarray:
    """(K,) measured contact force along the first contact's normal n (on the robot) [N]."""
    n = np.asarray(ControllerConfig.from_parameters(params["whole_body_controller"]).contact_normals[:3], float)
    return fo.matmul(series.contact_force, n / fo.norm(n))


def run_metrics(series: RunSeries, params: dict, distance, error, t_start: float = T_START, *,
                gravity: np.ndarray | None = None, gaps: dict | None = None) -> dict:
    """Every metric of one run (see the module docstring); ``gravity`` = g(q_k) (K, n), ``gaps``
    = :func:`bound_gaps` (both optional: left out of the metrics when not given)."""
    t = series.t
    tm = M.torque_metrics(t, series.tau, series.dt, t_start)
    tg = M.torque_metrics(t, series.tau - gravity, series.dt, t_start) if gravity is not None \
        else None
    force_excess = None
    if series.f_max.shape[1]:
        fn = normal_force(series, params)
        # the force measured at t_k acted during step k-1, under the f_max in force at t_{k-1}
        force_excess = M.max_excess(t[1:], fn[1:], series.f_max[:-1, 0], t_start)
    log = series.controller
    t_end = float(t[-1])          # a bag also has the answer to the sim's final state: not a tick
    w = log.window(t_start, t_end)
    run = M.RunMetrics(
        max_abs_tau=tm["max_abs_tau"], max_abs_tau_dot=tm["max_abs_tau_dot"],
        max_abs_tau_per_joint=tm["max_abs_tau_per_joint"],
        max_abs_tau_dot_per_joint=tm["max_abs_tau_dot_per_joint"],
        min_obstacle_distance=None if distance is None else M.min_over_window(t, distance, t_start),
        max_force_above_fmax=force_excess,
        rms_tracking_error=M.rms(t, error, t_start),
        qp_failures=log.count_since("hard_failures", t_start, t_end),
        slack_uses=log.count_since("slack_used", t_start, t_end),
        controller_solve=M.TimingStats.of(log.solve_time[w]),
        smoother_solve=M.TimingStats.of(series.smoother_solve_time)
        if series.smoother_solve_time.size else None)
    out = run.to_dict()
    out.update({
        "safe_commands": log.count_since("safe_commands", t_start, t_end),
        "lockstep_misses": int(np.count_nonzero(log.lockstep_misses[w])),
        "joints_over_yardstick": int(np.sum(np.array(tm["max_abs_tau_dot_per_joint"])
                                            > TAU_DOT_YARDSTICK)),
        "controller_solve_sampled": not log.every_tick,
        "window": [float(t_start), float(t[-1])],
        "source": series.source,
        "max_slack": float(np.nanmax(log.slack_max[w])) if np.any(w) else 0.0,
        "max_abs_tau_minus_g": tg["max_abs_tau"] if tg else None,
        "max_abs_tau_minus_g_per_joint": tg["max_abs_tau_per_joint"] if tg else None,
        **(gaps or {}),
        "peak_tau_dot_time": _peak_time(t, series.tau, t_start),
    })
    return out


def _peak_time(t, tau, t_start: float) -> float | None:
    """Time of the max |τ̇| sample in the window (the later sample of the difference) [s]."""
    rate = np.abs(np.diff(np.asarray(tau, float), axis=0)).max(axis=1)
    w = np.asarray(t, float)[1:] >= t_start - 1e-12
    return float(np.asarray(t)[1:][w][int(np.argmax(rate[w]))]) if np.any(w) else None


def in_process_metrics(scenario, method: str, sets: dict | None = None, *, brief: bool = False
                       ) -> tuple[dict, RunSeries, dict]:
    """One run of ``scenario`` in process (``system.closed_loop``: the loop that equals the ROS
    run) and its metrics as the main job computes them: (metrics, series, node parameters).
    ``brief``: the minimum distance from :func:`nearest_distances` (the same value, fewer steps
    computed) and no τ − g(q) metrics."""
    sets = sets or {}
    series = from_record(run_in_process(scenario, method=method, sets=sets))
    params = node_parameters(scenario, sets, method)
    x, ref = task_geometry(series, params, scenario)
    distance = (nearest_distances if brief else obstacle_distance)(series, scenario, params)
    m = run_metrics(series, params, distance, tracking_error(x, ref, params),
                    gravity=None if brief else gravity_torques(series, params),
                    gaps=bound_gaps(series, scenario))
    return m, series, params


def analyse(record, root: str | Path) -> RunAnalysis:
    """Series, geometry and metrics of one finished run (never raises: errors are kept)."""
    root = Path(root)
    if record.status != "ok":
        return RunAnalysis(record.key, record, None, error="; ".join(record.problems) or "failed")
    try:
        scenario, params = scenario_and_params(record)
        series = load_series(record, root)
        x, ref = task_geometry(series, params, scenario)
        dist = obstacle_distance(series, scenario, params)
        err = tracking_error(x, ref, params)
        m = run_metrics(series, params, dist, err, gravity=gravity_torques(series, params),
                        gaps=bound_gaps(series, scenario))
    except Exception as exc:  # noqa: BLE001 - a damaged or incomplete bag (SeriesError, the
        # readers' own errors, OSError): the row is reported as failed with the reason
        return RunAnalysis(record.key, record, None, error=f"{type(exc).__name__}: {exc}")
    return RunAnalysis(record.key, record, series, x, ref, dist, m)


def analyse_all(records: Sequence, root: str | Path, jobs: int | None = None) -> dict[str, RunAnalysis]:
    """:func:`analyse` for every record, in parallel worker processes."""
    jobs = jobs or min(len(records), os.cpu_count() or 1) or 1
    if jobs <= 1 or len(records) <= 1:
        out = [analyse(r, root) for r in records]
    else:
        with ProcessPoolExecutor(max_workers=jobs, initializer=quiet_worker) as pool:
            out = list(pool.map(analyse, records, [root] * len(records)))
    return {a.key: a for a in out}
