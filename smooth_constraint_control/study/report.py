"""Metrics of every run from its recorded series (:mod:`.bag_series`) and the results table.

Per run, over the metrics window t ≥ :data:`T_START` (DESIGN.md, "Metrics"; :mod:`.metrics`):
max |τ| and max |τ̇| (first difference of the commanded torque / dt), overall and per joint; the
minimum signed distance between the robot's collision primitives and the *real* obstacle
(:class:`~.obstacle_distance.RobotObstacleDistance` on the recorded joint positions and the
recorded raw obstacle positions); the maximum measured normal contact force above the original
f_max (the force measured at t_k acted during step k-1, so it is compared with the f_max in force
during that step); the RMS task tracking error (E2: ‖x_tool(q_k) − x^ref(t_k)‖ with the
sinusoid of the controller's parameters; E1: the tangential part of x_tool(q_k) − x_tool(q_0),
the held position); QP failures, slack and safe commands; lockstep misses; controller and
smoother solve times (median, p99).

:func:`write_report` writes ``table.md`` (Table I's layout with the paper's numbers as a reference
row, the ratio to the floor row and the 1000 N m/s per-joint yardstick; E1; the alternatives;
the targets of the main job, each with its measured value) and ``metrics.json``.
"""

from __future__ import annotations

import json
import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from . import metrics as M
from .series import RunSeries, from_bag
from .experiments import PAPER_TABLE_I

T_START = 1.0                 # metrics window start [s] (DESIGN.md)
TAU_DOT_YARDSTICK = 1000.0    # [N m/s] per joint: torque-rate limit of a current torque-controlled arm
FORCE_TOLERANCE = 0.5         # [N] E1: allowed contact force above the original f_max
E1_RATIO = 20.0               # E1: baseline max τ̇ / MPC max τ̇ at least
E2_RATIO = 95.0               # E2: (i) / (iv) at least (the paper's 32358 / 339)
FLOOR_FACTOR = 1.5            # E2: (iv) at most this times the floor row
TIE_TOL = 1e-3                # E2 ordering: rows within this relative difference are a tie, not ">"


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


# -- per run ---------------------------------------------------------------------------------------
def _scenario_and_params(record):
    from smooth_constraint_control.system.run_config import node_parameters, scenario_for_run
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
    scenario, _ = _scenario_and_params(record)
    series = from_bag(data, scenario)
    series.save(cache)
    return series


def task_geometry(series: RunSeries, params: dict, scenario) -> tuple[np.ndarray, np.ndarray]:
    """(tool positions, reference positions), each (K, 3): the reference is the E2 sinusoid
    x^ref(t) = c + A sin(2π f t) e, or the E1 hold at the tool position of q_0."""
    import pinocchio as pin
    from whole_body_controller.references import SinusoidReference
    from whole_body_controller.runtime import core_config

    from smooth_constraint_control.models.robot_model import load_robot_model

    cfg = core_config(params["whole_body_controller"])
    robot = load_robot_model(params["whole_body_controller"]["robot_description_file"] or None)
    data = robot.model.createData()
    fid = robot.frame_id(cfg.task_frame)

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
    from whole_body_controller.runtime import core_config
    cfg = core_config(params["whole_body_controller"])
    e = x - ref
    if cfg.in_contact:
        n = np.asarray(cfg.contact_normals[:3], float)
        n = n / np.linalg.norm(n)
        e = e - np.outer(e @ n, n)
    return e


def obstacle_distance(series: RunSeries, scenario, t_start: float = T_START) -> np.ndarray | None:
    """(K,) min signed distance robot – real obstacles [m] (NaN before ``t_start``)."""
    if not series.obstacle_ids:
        return None
    from smooth_constraint_control.models.obstacle_distance import RobotObstacleDistance
    from smooth_constraint_control.models.robot_model import load_robot_model
    geo = RobotObstacleDistance(load_robot_model())
    radii = np.array(scenario.obstacle_radii, float)
    out = np.full(len(series.t), np.nan)
    for k in np.flatnonzero(series.t >= t_start - 1e-12):
        out[k] = geo.closest(series.q[k], series.obstacles[k], radii)
    return out


def normal_force(series: RunSeries, params: dict) -> np.ndarray:
    """(K,) measured contact force along the first contact's normal n (on the robot) [N]."""
    from whole_body_controller.runtime import core_config
    n = np.asarray(core_config(params["whole_body_controller"]).contact_normals[:3], float)
    return series.contact_force @ (n / np.linalg.norm(n))


def run_metrics(series: RunSeries, params: dict, distance, error, t_start: float = T_START) -> dict:
    """Every metric of one run (see the module docstring)."""
    t = series.t
    tm = M.torque_metrics(t, series.tau, series.dt, t_start)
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
    })
    return out


def analyse(record, root: str | Path) -> RunAnalysis:
    """Series, geometry and metrics of one finished run (never raises: errors are kept)."""
    root = Path(root)
    if record.status != "ok":
        return RunAnalysis(record.key, record, None, error="; ".join(record.problems) or "failed")
    try:
        scenario, params = _scenario_and_params(record)
        series = load_series(record, root)
        x, ref = task_geometry(series, params, scenario)
        dist = obstacle_distance(series, scenario)
        err = tracking_error(x, ref, params)
        m = run_metrics(series, params, dist, err)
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
        from .experiments import _quiet_worker
        with ProcessPoolExecutor(max_workers=jobs, initializer=_quiet_worker) as pool:
            out = list(pool.map(analyse, records, [root] * len(records)))
    return {a.key: a for a in out}


# -- targets ---------------------------------------------------------------------------------------
@dataclass
class Target:
    name: str
    measured: str
    ok: bool | None           # None: a row it needs is missing

    def to_dict(self) -> dict:
        return {"name": self.name, "measured": self.measured, "ok": self.ok}


def _m(an: dict[str, RunAnalysis], key: str, name: str):
    a = an.get(key)
    return None if a is None or not a.metrics else a.metrics.get(name)


def targets(an: dict[str, RunAnalysis]) -> list[Target]:
    """The main job's targets (issue: "Targets") from the measured metrics."""
    rate = {k: _m(an, k, "max_abs_tau_dot") for k in ("e2_i", "e2_ii", "e2_iii", "e2_iv", "e2_floor")}
    out = []
    seq = [rate[k] for k in ("e2_i", "e2_ii", "e2_iii", "e2_iv")]
    if all(v is not None for v in seq):
        strict = [a > b * (1 + TIE_TOL) for a, b in zip(seq, seq[1:])]
        text = f"{seq[0]:.0f}" + "".join(f" {'>' if ok else ('=' if abs(a - b) <= TIE_TOL * b else '<')} {b:.0f}"
                                         for ok, a, b in zip(strict, seq, seq[1:]))
        out.append(Target("E2: max |τ̇| ordering (i) > (ii) > (iii) > (iv)", text, all(strict)))
    else:
        out.append(Target("E2: max |τ̇| ordering (i) > (ii) > (iii) > (iv)", "rows missing", None))
    i, iv, floor = rate["e2_i"], rate["e2_iv"], rate["e2_floor"]
    out.append(Target(f"E2: (i) / (iv) ≥ {E2_RATIO:g}",
                      f"{i / iv:.1f}" if i and iv else "rows missing",
                      (i / iv >= E2_RATIO) if i and iv else None))
    out.append(Target(f"E2: (iv) ≤ {FLOOR_FACTOR:g} × floor",
                      f"{iv:.0f} vs {FLOOR_FACTOR * floor:.1f} ({iv / floor:.0f} × floor)"
                      if iv and floor else "rows missing",
                      (iv <= FLOOR_FACTOR * floor) if iv and floor else None))
    out.append(Target(f"E2: (iv) ≤ {TAU_DOT_YARDSTICK:g} N m/s",
                      f"{iv:.0f} N m/s" if iv else "row missing",
                      (iv <= TAU_DOT_YARDSTICK) if iv else None))
    keys = [k for k in ("e2_i", "e2_ii", "e2_iii", "e2_iv", "e2_floor") if _m(an, k, "min_obstacle_distance") is not None]
    if keys:
        d = {k: _m(an, k, "min_obstacle_distance") for k in keys}
        out.append(Target("E2: min distance to the real obstacle ≥ 0 in every row",
                          ", ".join(f"{_short(k)} {v * 1000:+.1f} mm" for k, v in d.items()),
                          all(v >= 0 for v in d.values()) and len(keys) == 5))
    else:
        out.append(Target("E2: min distance to the real obstacle ≥ 0 in every row", "rows missing", None))
    ex = _m(an, "e1_mpc", "max_force_above_fmax")
    out.append(Target(f"E1: contact force above the original f_max ≤ {FORCE_TOLERANCE:g} N (MPC)",
                      f"{ex:+.3f} N" if ex is not None else "row missing",
                      (ex <= FORCE_TOLERANCE) if ex is not None else None))
    b, m = _m(an, "e1_baseline", "max_abs_tau_dot"), _m(an, "e1_mpc", "max_abs_tau_dot")
    out.append(Target(f"E1: max |τ̇| baseline / MPC ≥ {E1_RATIO:g}",
                      f"{b:.0f} / {m:.1f} = {b / m:.1f}" if b and m else "rows missing",
                      (b / m >= E1_RATIO) if b and m else None))
    return out


def _short(key: str) -> str:
    return {"e2_i": "(i)", "e2_ii": "(ii)", "e2_iii": "(iii)", "e2_iv": "(iv)", "e2_floor": "floor",
            "e1_baseline": "baseline", "e1_mpc": "MPC"}.get(key, key.split("_", 1)[-1])


# -- table -----------------------------------------------------------------------------------------
def _f(v, fmt="{:.1f}", none="—"):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return none
    return fmt.format(v)


def _mm(v, fmt="{:.1f}"):
    """Metres shown in millimetres."""
    return _f(None if v is None else 1000.0 * v, fmt)


def _duration(seconds: float) -> str:
    return f"{seconds * 1e6:.0f} µs" if seconds < 1e-3 else f"{seconds * 1e3:.1f} ms"


def _timing(stats) -> str:
    """"median / p99" of a TimingStats dict; "not recorded" without samples."""
    if not stats or not stats.get("count"):
        return "not recorded"
    return f"{_duration(stats['median'])} / {_duration(stats['p99'])}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """A Markdown table; a "|" inside a cell is escaped."""
    def line(cells):
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"
    return [line(header), "|" + "|".join("---" for _ in header) + "|", *(line(r) for r in rows)]


def _qp(m: dict) -> str:
    return f"{m['qp_failures']} / {m['slack_uses']} / {m['safe_commands']}"


def render_table(an: dict[str, RunAnalysis], *, mode: str, quick: bool, durations: dict) -> str:
    """``table.md``."""
    how = "over ROS in lockstep, recorded to rosbag2/MCAP bags" if mode == "ros" else \
        "in one process (closed_loop.run_in_process), same loop as over ROS"
    lines = ["# Results", "",
             f"Measured {how}; {'quick variant: ' if quick else ''}runs of "
             + ", ".join(f"{k} {v:g} s" for k, v in sorted(durations.items()))
             + f". Every metric is computed from the recorded series over t ≥ {T_START:g} s "
             "(smooth_constraint_control/study/report.py). τ̇ = first difference of the commanded "
             "torque / dt (dt = 1 ms).", ""]
    failed = [a for a in an.values() if a.error]
    e2 = ["e2_i", "e2_ii", "e2_iii", "e2_iv", "e2_floor"]
    have = [k for k in e2 if k in an and an[k].metrics]
    if have:
        floor = _m(an, "e2_floor", "max_abs_tau_dot")
        base = _m(an, "e2_i", "max_abs_tau_dot")
        paper_i = PAPER_TABLE_I["e2_i"][1]
        lines += ["## Table I: E2, obstacle avoidance", ""]
        head = ["", *(_short(k) for k in have)]
        body = [
            ["max |τ| [N m]", *(_f(_m(an, k, "max_abs_tau")) for k in have)],
            ["max |τ| [N m], paper", *(_f(PAPER_TABLE_I.get(k, (None,))[0]) for k in have)],
            ["max |τ̇| [N m/s]", *(_f(_m(an, k, "max_abs_tau_dot"), "{:.0f}") for k in have)],
            ["max |τ̇| [N m/s], paper", *(_f(PAPER_TABLE_I.get(k, (None, None))[1], "{:.0f}")
                                            for k in have)],
            ["max |τ̇| / floor", *(_f(_m(an, k, "max_abs_tau_dot") / floor, "{:.0f}")
                                     if floor else "—" for k in have)],
            ["(i) / row", *(_f(base / _m(an, k, "max_abs_tau_dot"), "{:.1f}") if base else "—"
                            for k in have)],
            ["(i) / row, paper", *(_f(paper_i / PAPER_TABLE_I[k][1], "{:.1f}")
                                   if k in PAPER_TABLE_I else "—" for k in have)],
            [f"joints above {TAU_DOT_YARDSTICK:g} N m/s", *(str(_m(an, k, "joints_over_yardstick"))
                                                            for k in have)],
            ["min distance to the real obstacle [mm]", *(_mm(_m(an, k, "min_obstacle_distance"), "{:+.1f}")
                                                          for k in have)],
            ["RMS tracking error [mm]", *(_mm(_m(an, k, "rms_tracking_error")) for k in have)],
            ["QP failures / slack / safe", *(_qp(an[k].metrics) for k in have)],
            ["controller solve median / p99", *(_timing(an[k].metrics["controller_solve"]) for k in have)],
            ["smoother step median / p99", *(_timing(an[k].metrics["smoother_solve"])
                                             for k in have)],
        ]
        lines += _table(head, body) + [""]
        lines += [f"Per joint max |τ̇| [N m/s] (yardstick: {TAU_DOT_YARDSTICK:g} N m/s per "
                  "joint, the torque-rate limit of a current torque-controlled arm):", ""]
        n = len(an[have[0]].metrics["max_abs_tau_dot_per_joint"])
        lines += _table(["row", *(f"j{j + 1}" for j in range(n))],
                        [[_short(k), *(f"{v:.0f}" for v in an[k].metrics["max_abs_tau_dot_per_joint"])]
                         for k in have]) + [""]
    e1 = [k for k in ("e1_baseline", "e1_mpc") if k in an and an[k].metrics]
    if e1:
        lines += ["## E1: force limit (Fig. 9-10)", ""]
        base = _m(an, "e1_baseline", "max_abs_tau_dot")
        body = [
            ["max |τ| [N m]", *(_f(_m(an, k, "max_abs_tau")) for k in e1)],
            ["max |τ̇| [N m/s]", *(_f(_m(an, k, "max_abs_tau_dot"), "{:.1f}") for k in e1)],
            ["baseline / row", *(_f(base / _m(an, k, "max_abs_tau_dot"), "{:.1f}") if base else "—"
                                 for k in e1)],
            [f"joints above {TAU_DOT_YARDSTICK:g} N m/s", *(str(_m(an, k, "joints_over_yardstick"))
                                                            for k in e1)],
            ["max contact force above f_max [N]", *(_f(_m(an, k, "max_force_above_fmax"), "{:+.3f}")
                                                     for k in e1)],
            ["RMS tangential position error [mm]", *(_mm(_m(an, k, "rms_tracking_error"), "{:.3f}")
                                                      for k in e1)],
            ["QP failures / slack / safe", *(_qp(an[k].metrics) for k in e1)],
            ["controller solve median / p99", *(_timing(an[k].metrics["controller_solve"]) for k in e1)],
            ["smoother step median / p99", *(_timing(an[k].metrics["smoother_solve"])
                                             for k in e1)],
        ]
        lines += _table(["", *(_short(k) for k in e1)], body) + [""]
    alt_rows = []
    for exp, ref_keys in (("E1", ("e1_baseline", "e1_mpc")), ("E2", ("e2_i", "e2_ii", "e2_iii", "e2_iv"))):
        for k in [*ref_keys, *(f"{exp.lower()}_{m}" for m in
                               ("linear_ramp", "quintic", "ruckig", "lowpass"))]:
            a = an.get(k)
            if a is None or not a.metrics:
                continue
            m = a.metrics
            viol = (f"{m['max_force_above_fmax']:+.3f} N above f_max" if exp == "E1"
                    else f"{m['min_obstacle_distance'] * 1000:+.1f} mm min distance")
            alt_rows.append([exp, a.row.method if a.row.role == "alternative" else _short(k),
                             f"{m['max_abs_tau']:.1f}", f"{m['max_abs_tau_dot']:.0f}", viol,
                             f"{m['rms_tracking_error'] * 1000:.1f}"])
    if alt_rows:
        lines += ["## Methods: the paper's MPC and the alternatives", "",
                  "Violation: E1, the measured contact force above the original f_max (≤ 0: never "
                  "above); E2, the minimum signed distance to the real obstacle (< 0: penetration).", ""]
        lines += _table(["experiment", "method", "max |τ| [N m]", "max |τ̇| [N m/s]",
                         "violation", "RMS error [mm]"], alt_rows) + [""]
    lines += ["## Targets", ""]
    lines += _table(["target", "measured", "met"],
                    [[t.name, t.measured, {True: "yes", False: "**no**", None: "—"}[t.ok]]
                     for t in targets(an)]) + [""]
    lock = [k for k, a in an.items() if a.metrics and a.metrics.get("lockstep_misses")]
    if lock:
        lines += ["**Lockstep misses** (the controller answered without the MPC step's bounds after "
                  "its wall-clock timeout, so these runs may differ from `--in-process`; rerun "
                  "them on a less loaded machine): "
                  + ", ".join(f"{k} {an[k].metrics['lockstep_misses']}" for k in lock), ""]
    codes = {a.record.code for a in an.values() if getattr(a.record, "code", "")}
    if len(codes) > 1:
        lines += [f"**The rows were made with {len(codes)} different versions of the code** (it "
                  "changed between runs): rerun them all for one consistent table.", ""]
    if failed:
        lines += ["## Failed runs", ""] + [f"- {a.key}: {a.error}" for a in failed] + [""]
    return "\n".join(lines)


def write_report(results: str | Path, records: Sequence, *, quick: bool = False,
                 jobs: int | None = None) -> dict[str, RunAnalysis]:
    """Analyse the finished runs; write ``table.md`` and ``metrics.json``; return the analyses."""
    root = Path(results)
    root.mkdir(parents=True, exist_ok=True)
    an = analyse_all(list(records), root, jobs)
    modes = sorted({r.mode for r in records}) or ["ros"]
    durations = {}
    for r in records:
        durations[r.row.scenario.removesuffix(".yaml")] = r.duration
    (root / "table.md").write_text(render_table(an, mode=modes[0], quick=quick, durations=durations)
                                   + "\n")
    doc = {"mode": modes[0], "quick": quick, "t_start": T_START,
           "yardstick_tau_dot": TAU_DOT_YARDSTICK,
           "paper_table_i": {k: {"max_abs_tau": v[0], "max_abs_tau_dot": v[1]}
                             for k, v in PAPER_TABLE_I.items()},
           "rows": {k: {"spec": a.record.spec, "mode": a.record.mode, "duration": a.record.duration,
                        "code": a.record.code,
                        "status": a.record.status, "data": a.record.data,
                        "wall_time": a.record.wall_time, "error": a.error, "metrics": a.metrics}
                    for k, a in an.items()},
           "targets": [t.to_dict() for t in targets(an)]}
    (root / "metrics.json").write_text(json.dumps(doc, indent=1, default=_json_default) + "\n")
    return an


def _json_default(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(type(v).__name__)


# -- README ----------------------------------------------------------------------------------------
README_BEGIN = "<!-- results: generated from results/table.md by `python -m smooth_constraint_control.study.report --readme` -->"
README_END = "<!-- end of results -->"


def sync_readme(table: str | Path, readme: str | Path) -> bool:
    """Put ``table``'s text (below its title) between the README's result markers; True if the
    README changed. ValueError if the README has no markers."""
    text = Path(readme).read_text()
    if README_BEGIN not in text or README_END not in text:
        raise ValueError(f"{readme}: no results markers ({README_BEGIN!r} ... {README_END!r})")
    body = Path(table).read_text().split("\n", 1)[1].strip()   # drop the "# Results" title
    body = body.replace("\n## ", "\n### ")                    # one level below the README's section
    head, rest = text.split(README_BEGIN, 1)
    _, tail = rest.split(README_END, 1)
    new = f"{head}{README_BEGIN}\n{body}\n{README_END}{tail}"
    if new != text:
        Path(readme).write_text(new)
        return True
    return False


def main(argv: Sequence[str] | None = None) -> int:
    import argparse
    parser = argparse.ArgumentParser(description="Results table tools of the main job")
    parser.add_argument("--readme", metavar="RESULTS", default=None,
                        help="copy RESULTS/table.md into README.md's results section")
    args = parser.parse_args(argv)
    if args.readme:
        from smooth_constraint_control.contract.paths import SOURCE_ROOT
        changed = sync_readme(Path(args.readme) / "table.md", SOURCE_ROOT / "README.md")
        print("README.md results section " + ("updated" if changed else "already up to date"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
