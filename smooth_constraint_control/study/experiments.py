"""The main job: the paper's experiments E1 and E2 (Table I) and the alternatives, in one command.

    python -m smooth_constraint_control.study.experiments [--in-process] [--quick] [--results DIR]
        [--rows e2_i,e2_iv] [--jobs N] [--no-composed] [--resume] [--set controller.obstacle_dt=0.1]
        [--report-only] [--no-figures] [--no-videos]

Each row of :data:`ROWS` is one run: over ROS in lockstep (``smooth_constraint_control.system.run``,
the three nodes and the recorder) recorded to ``DIR/bags/<row>/`` (rosbag2, MCAP), or with
``--in-process`` the same loop in one process (:func:`~.closed_loop.run_in_process`), its series
kept in ``DIR/series/<row>.npz``. Then :mod:`.report` computes every metric from the recorded
series (``DIR/table.md``, ``DIR/metrics.json``; the wall-clock values, which change from run to
run, in ``DIR/timing.md`` and ``DIR/timing.json``) and :mod:`.figures` draws Fig. 9-12 and the
methods comparison (``DIR/*.png``), and :mod:`.video` renders the videos from the bags (Table I's
(i) and (iv) side by side, E1's MPC row: ``DIR/video_e2.mp4``, ``DIR/video_e1.mp4``, README's loop
``DIR/video_e2.gif``; ``--no-videos``: none).

Rows (:mod:`.rows`; DESIGN.md, "Experiments"): E1 baseline (method ``none``; the controller's
min-jerk term W‖q̈ − q̈_prev‖², W = 1e-3, Q = I, R = 1e-6, in every E1 row) and E1 with the MPC
of eq. 14; E2 (i) ``none``, (ii) eq. 19 with N_T = 1.5 s and α/β = 1e5, (iii) eq. 20-21 with the
same, (iv) eq. 20-21 with α/β = 1e3 and the floor row (the obstacle never moves), on Table I's
scenario (``e2_onto_tool.yaml``) and on the late approach (``e2_obstacle.yaml``); the
alternatives ``linear_ramp``, ``quintic``, ``ruckig``, ``lowpass`` on E1 and Table I's E2. Every
row of one scenario runs the same controller; only the smoother differs.

``--quick``: the same rows cut at :data:`QUICK_DURATION` (after the events that matter: E1's
drops at 5 s and 6 s, E2's jumps at 3.8 s and 5.8 s), into ``DIR`` = ``results/quick`` by default.
A partial run (``--rows`` naming some rows only, ``--duration``, ``--set``) goes to
``results/partial`` by default, never over the committed full results in ``results/``.

Before each run a line ``run k of N: <row> (<label>; <scenario>, method <m>)``, then a progress
bar per run in sim seconds; ``--jobs N`` runs N ROS runs at once, each in its own ROS domain
(then one bar over all runs, ``runs k/N done``; default: 2, or 1 on a one-core machine), each
one's nodes composed in one process (``system.container``; the same bags, one core per run;
``--no-composed``: four processes per run). Ctrl-C stops the running runs cleanly (every process
stopped, their partial bags removed) and keeps what finished: the table and figures are made
from the finished rows; ``--resume`` reuses the finished rows of an earlier invocation made with
the same rows, run length, configuration files and code (a hash of them is kept with each run;
a run during which the code changed is marked failed). A complete run of every row into the
default ``results/`` also writes the table into README.md's results section
(:func:`.report.sync_readme`).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path
from typing import Sequence

from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.paths import SOURCE_ROOT
from smooth_constraint_control.system.run_config import parse_sets

from . import figures, report, video
from .layout import Layout
from .rows import QUICK_DURATION, ROW_BY_KEY, ROWS, select_rows, with_sets
from .runs import run_rows

#: Runs at once by default: two (each one's nodes composed: one core per run), one on one core.
DEFAULT_JOBS = min(2, os.cpu_count() or 1)


def _results_dir(args) -> tuple[Path, bool]:
    """(the results folder, whether the run is partial): --results, else results/quick with
    --quick, results/partial for some rows only or with --duration or --set (said), results/."""
    partial = ({r.key for r in select_rows(args.rows)} != {r.key for r in ROWS}
               or args.duration is not None or bool(args.set))
    results = Path(args.results or ("results/quick" if args.quick else
                                     "results/partial" if partial else "results"))
    if partial and args.results is None and not args.quick:
        print(f"a partial run: its results go to {results} (results/ holds the full job; "
              "--results DIR to choose)")
    return results, partial


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--in-process", action="store_true",
                        help="run the closed loop in one process, without ROS")
    parser.add_argument("--quick", action="store_true",
                        help=f"shorter runs around the events ({QUICK_DURATION})")
    parser.add_argument("--results", default=None,
                        help="results folder (default: results, or results/quick with --quick)")
    parser.add_argument("--rows", default=None,
                        help=f"comma-separated rows or prefixes (default all: {', '.join(ROW_BY_KEY)})")
    parser.add_argument("--duration", type=float, default=None,
                        help="run length of every row [sim s] (a smoke test; default: the scenario's)")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.NAME=VALUE",
                        help="parameter override for every row (SECTION: controller, smoother, sim)")
    parser.add_argument("--jobs", type=int, default=DEFAULT_JOBS,
                        help=f"ROS runs at once, each in its own ROS domain (default {DEFAULT_JOBS})")
    parser.add_argument("--composed", action=argparse.BooleanOptionalAction, default=True,
                        help="each ROS run's nodes in one process (system.container; the same "
                             "bags); --no-composed: four processes per run")
    parser.add_argument("--resume", action="store_true",
                        help="keep finished runs of an earlier invocation with the same code and parameters")
    parser.add_argument("--report-only", action="store_true",
                        help="run nothing: table, metrics and figures of the runs already in DIR")
    parser.add_argument("--no-figures", action="store_true", help="table and metrics only")
    parser.add_argument("--no-videos", action="store_true",
                        help="no videos (study.video: MuJoCo's offscreen renderer)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs {args.jobs}: at least 1")
    try:
        results, partial = _results_dir(args)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1

    def on_signal(_signum, _frame):
        raise KeyboardInterrupt

    # Ctrl-C and SIGTERM stop cleanly (also when started in the background, where SIGINT is
    # inherited as ignored)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        rows = with_sets(select_rows(args.rows), parse_sets(args.set))
        if args.report_only:
            layout = Layout(results)
            records = [r for r in (layout.load_record(row.key) for row in rows) if r is not None]
            interrupted = False
        else:
            records, interrupted = run_rows(rows, results, in_process=args.in_process,
                                            quick=args.quick, jobs=args.jobs, resume=args.resume,
                                            progress=not args.no_progress, duration=args.duration,
                                            composed=args.composed)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    if interrupted:
        print(f"interrupted: {len(records)} finished run(s) kept in {results}; "
              "--resume continues", file=sys.stderr)
    try:
        analysis = report.write_report(results, records, quick=args.quick)
        if not args.no_figures:
            for path in figures.make_figures(results, analysis):
                print(f"figure: {path}")
        if not (args.no_figures or args.no_videos):
            for path in video.make_videos(results, [r.key for r in records if r.status == "ok"]):
                print(f"video: {path}")
    except KeyboardInterrupt:
        print("interrupted while writing the report", file=sys.stderr)
        return 130
    print(f"table: {results / 'table.md'}")
    print(f"metrics: {results / 'metrics.json'}")
    failed = [r.key for r in records if r.status != "ok"]
    complete = not (interrupted or failed or args.quick or partial) and len(records) == len(ROWS)
    if complete and args.results is None:   # the full job into results/: README shows this table
        readme = SOURCE_ROOT / "README.md"
        try:
            if report.sync_readme(results / "table.md", readme):
                print(f"README: results section updated ({readme})")
        except (OSError, ValueError) as exc:
            print(f"README not updated: {exc}", file=sys.stderr)
    if failed:
        print(f"failed runs: {', '.join(failed)}", file=sys.stderr)
    return 130 if interrupted else (1 if failed else 0)


if __name__ == "__main__":
    sys.exit(main())
