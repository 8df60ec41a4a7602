"""The α/β × N_T map of the obstacle MPC (paper §IV.B, the discussion of the ratio α/β, quantified).

    python -m smooth_constraint_control.study.sweep [--results results] [--jobs 2] [--duration 8]
        [--resume] [--no-progress] [--address tcp://HOST:8786]      (``make sweep``)

For the methods ``mpc`` (eq. 19) and ``mpc_dynamic`` (eq. 20-21), α/β ∈ {1e1, ..., 1e7} (β = 1)
and N_T ∈ {0.5, 1.0, 1.5, 2.0, 3.0} s, Table I's E2 (``rows.TABLE_I``) is run in process
(:func:`~smooth_constraint_control.system.closed_loop.run_in_process`: the same loop, node
configs and numbers as over ROS, checked bit for bit by ``test/test_system_equality.py``), plus
the raw bound (method ``none``) once as the reference. N_T is the scenario's ``preview_horizon``
(the smoother's ``preview_horizon`` is bound to it): each point runs the loaded scenario with it replaced
(``dataclasses.replace``), which the player's previews and the smoother's horizon both take.

The points run on the study's engine (:mod:`.engine`, Dask distributed: a local cluster of
``--jobs`` worker processes, or an existing scheduler with ``--address``), as ``make study`` does.

Per point, over the metrics window t ≥ 1 s and with the main job's own functions
(:mod:`.analysis`): max |τ̇|, max |τ − g(q)|, min distance robot – real obstacle, how far the
smoothed sphere stays from the real one (mean and max of ‖c̄ − c‖ + (r̄ − r)), the time of the
peak, QP failures. Written to ``DIR/sweep.json``; the figure is ``DIR/fig_sweep.png``
(:mod:`.figures_sweep`). Each finished point is kept in ``DIR/sweep/<point>.json``; ``--resume``
reuses those made by the same code, scenario and run length.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Sequence

from smooth_constraint_control.system.run_config import scenario_for_run

from . import analysis
from .engine import Engine, cached_result, run_command
from .layout import code_hash, inputs_fingerprint
from .rows import TABLE_I
from .figures_sweep import fig_sweep

METHODS = ("mpc", "mpc_dynamic")
RATIOS = tuple(10.0 ** k for k in range(1, 8))
HORIZONS = (0.5, 1.0, 1.5, 2.0, 3.0)
#: The paper's rows in the map: (method, α/β, N_T)
PAPER_POINTS = {"ii": ("mpc", 1e5, 1.5), "iii": ("mpc_dynamic", 1e5, 1.5),
                "iv": ("mpc_dynamic", 1e3, 1.5)}
METRICS = ("max_abs_tau_dot", "peak_tau_dot_time", "max_abs_tau_minus_g", "min_obstacle_distance",
           "obstacle_gap_mean", "obstacle_gap_max", "qp_failures", "slack_uses", "safe_commands")


def points() -> list[dict]:
    """The raw reference, then every (method, α/β, N_T) of the map."""
    out = [{"method": "none", "ratio": None, "horizon": None}]
    out += [{"method": m, "ratio": r, "horizon": h} for m in METHODS for h in HORIZONS
            for r in RATIOS]
    return out


def point_name(p: dict) -> str:
    if p["method"] == "none":
        return "none"
    return f"{p['method']}_r1e{round(math.log10(p['ratio']))}_nt{p['horizon']:g}"


def run_point(p: dict, scenario_file: str, duration: float | None) -> dict:
    """One point in process: its metrics (the main job's functions on its series)."""
    scenario = scenario_for_run(scenario_file, duration)
    if p["horizon"] is not None:
        scenario = dataclasses.replace(scenario, preview_horizon=float(p["horizon"]))
    sets = {"smoother": {"alpha": float(p["ratio"]), "beta": 1.0}} if p["ratio"] else {}
    m, _, params = analysis.in_process_metrics(scenario, p["method"], sets)
    horizon = params["constraint_smoother"]["preview_horizon"]
    return {**p, "smoother_horizon": horizon, **{k: m[k] for k in METRICS}}


def sweep(results: str | Path, *, jobs: int = 2, duration: float | None = None,
          resume: bool = False, progress: bool = True,
          selection: Sequence[dict] | None = None, address: str | None = None) -> dict:
    """Run the map (or ``selection`` of its points) into ``DIR/sweep/`` on the study's engine
    (:mod:`.engine`: a local cluster of ``jobs`` worker processes, or the Dask scheduler at
    ``address``); the sweep.json document."""
    root = Path(results)
    cache = root / "sweep"
    cache.mkdir(parents=True, exist_ok=True)
    scenario_file = TABLE_I.scenario
    code = code_hash()
    todo, done = [], {}
    for p in (selection or points()):
        fp = inputs_fingerprint([p, duration], scenario_file, code)
        old = cached_result(cache / f"{point_name(p)}.json", fp) if resume else None
        if old is not None:
            done[point_name(p)] = old
        else:
            todo.append((p, fp))
    fps = {point_name(p): fp for p, fp in todo}

    def keep(name: str, result: dict) -> None:
        out = {**result, "fingerprint": fps[name], "code": code}
        (cache / f"{name}.json").write_text(json.dumps(out, indent=1) + "\n")
        done[name] = out

    with Engine(address, jobs) as engine:
        engine.run(run_point, [(point_name(p), (p, scenario_file, duration)) for p, _ in todo],
                   keep, progress=progress, desc="sweep", initial=len(done),
                   total=len(todo) + len(done),
                   postfix=lambda name, out: f"last: {name} {out['max_abs_tau_dot']:.0f} N m/s")
    ordered = [done[point_name(p)] for p in (selection or points()) if point_name(p) in done]
    doc = {"scenario": scenario_file, "duration": duration, "mode": "in-process",
           "t_start": analysis.T_START, "methods": list(METHODS), "ratios": list(RATIOS),
           "horizons": list(HORIZONS), "beta": 1.0,
           "paper_points": {k: list(v) for k, v in PAPER_POINTS.items()},
           "points": [{k: v for k, v in d.items() if k != "fingerprint"} for d in ordered]}
    (root / "sweep.json").write_text(json.dumps(doc, indent=1) + "\n")
    return doc


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", default="results", help="results folder (default: results)")
    parser.add_argument("--jobs", type=int, default=2,
                        help="runs at once (worker processes of the local Dask cluster)")
    parser.add_argument("--address", default=None,
                        help="an existing Dask scheduler (tcp://host:8786) instead of a local cluster")
    parser.add_argument("--duration", type=float, default=None,
                        help="run length [sim s] (default: the scenario's, 8 s)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the points of an earlier sweep made by the same code")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--no-figure", action="store_true", help="sweep.json only")
    args = parser.parse_args(argv)
    doc, status = run_command(
        lambda: sweep(args.results, jobs=args.jobs, duration=args.duration, resume=args.resume,
                      progress=not args.no_progress, address=args.address),
        Path(args.results) / "sweep", "--resume continues")
    if status is not None:
        return status
    print(f"sweep: {Path(args.results) / 'sweep.json'} ({len(doc['points'])} runs)")
    if not args.no_figure:
        print(f"figure: {fig_sweep(doc, Path(args.results) / 'fig_sweep.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
