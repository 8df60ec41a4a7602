"""How Table I moves with the E2 geometry: rows (i)-(iv) of the main job, in process, on
config/e2_onto_tool.yaml with one of its settings changed at a time (docs/study.md).

    .venv/bin/python scripts/e2_geometry_scan.py [--jobs 2] [--out docs/e2_geometry_scan.md]

Settings varied: where the sphere lands at 3.8 s (its y offset from the path centre), where it
waits before (the size of its jump), the controller's safety distance d_safe. Each line is the
four rows with the main job's parameters (smooth_constraint_control.study.rows) and its
metrics (study.analysis, over t >= 1 s): max |tau_dot| of (i)-(iv), (i)/(iv), min distance to the
real obstacle of (i) and the least of (ii)-(iv), the time of each row's peak.
"""

from __future__ import annotations

import argparse
import copy
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from smooth_constraint_control.contract.paths import config_path  # noqa: E402
from smooth_constraint_control.study import analysis, rows  # noqa: E402
from smooth_constraint_control.study.series import from_record  # noqa: E402
from smooth_constraint_control.system.closed_loop import run_in_process  # noqa: E402
from smooth_constraint_control.system.run_config import node_parameters, scenario_for_run  # noqa: E402

#: (land y [m], wait y [m], d_safe [m]); the first line is config/e2_onto_tool.yaml itself
SETTINGS = [(-0.225, -0.35, 0.03),
            (-0.2175, -0.35, 0.03), (-0.23, -0.35, 0.03),      # where it lands
            (-0.225, -0.40, 0.03), (-0.225, -0.55, 0.03),      # how far it jumps
            (-0.22, -0.35, 0.02), (-0.2175, -0.35, 0.01),      # d_safe, landing as close
            (-0.215, -0.55, 0.01)]


def _scenario(land: float, wait: float, d_safe: float, folder: Path) -> Path:
    doc = yaml.safe_load(config_path(rows.TABLE_I.scenario).read_text())
    doc = copy.deepcopy(doc)
    doc["controller"]["safety_distance"] = d_safe
    sched = doc["schedules"]["obstacles"]["obstacle_1"]
    sched[0]["position"]["offset"][1] = sched[2]["position"]["offset"][1] = wait
    sched[1]["position"]["offset"][1] = land
    path = folder / f"scan_{land}_{wait}_{d_safe}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _row(args) -> tuple:
    path, key = args
    row = rows.ROW_BY_KEY[key]
    scenario = scenario_for_run(path)
    series = from_record(run_in_process(scenario, method=row.method, sets=row.sets))
    params = node_parameters(scenario, row.sets, row.method)
    x, ref = analysis.task_geometry(series, params, scenario)
    m = analysis.run_metrics(series, params, analysis.obstacle_distance(series, scenario),
                             analysis.tracking_error(x, ref, params))
    return m["max_abs_tau_dot"], m["min_obstacle_distance"], m["peak_tau_dot_time"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", default=None, help="also write the table to this file")
    args = parser.parse_args(argv)
    keys = rows.TABLE_I.keys[:4]
    lines = ["| lands at y [m] | waits at y [m] | d_safe [mm] | (i) | (ii) | (iii) | (iv) "
             "| (i)/(iv) | d_min (i) / (ii)-(iv) [mm] | t of peak (i) / (ii) / (iii) / (iv) [s] |",
             "|" + "---|" * 10]
    with tempfile.TemporaryDirectory() as tmp, ProcessPoolExecutor(args.jobs) as pool:
        paths = [_scenario(*s, Path(tmp)) for s in SETTINGS]
        results = list(pool.map(_row, [(p, k) for p in paths for k in keys]))
    for n, (land, wait, d_safe) in enumerate(SETTINGS):
        res = results[4 * n:4 * n + 4]
        rate = [r[0] for r in res]
        line = (f"| {land:g} | {wait:g} | {1000 * d_safe:g} | "
                + " | ".join(f"{v:.0f}" for v in rate) + f" | {rate[0] / rate[3]:.0f} | "
                f"{1000 * res[0][1]:+.1f} / {1000 * min(r[1] for r in res[1:]):+.1f} | "
                + " / ".join(f"{r[2]:.3f}" for r in res) + " |")
        lines.append(line)
        print(line, flush=True)
    if args.out:
        Path(args.out).write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
