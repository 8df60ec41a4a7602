"""The main job: the paper's experiments E1 and E2 (Table I) and the alternatives, in one command.

    python -m smooth_constraint_control.study.experiments [--in-process] [--quick] [--results DIR]
        [--rows e2_i,e2_iv] [--jobs 2] [--resume] [--set controller.obstacle_dt=0.1]
        [--report-only] [--no-figures]

Each row of :data:`ROWS` is one run: over ROS in lockstep (``smooth_constraint_control.system.run``,
the three nodes and the recorder) recorded to ``DIR/bags/<row>/`` (rosbag2, MCAP), or with
``--in-process`` the same loop in one process (:func:`~.closed_loop.run_in_process`), its series
kept in ``DIR/series/<row>.npz``. Then :mod:`.report` computes every metric from the recorded
series (``DIR/table.md``, ``DIR/metrics.json``) and :mod:`.figures` draws Fig. 9-12 and the
methods comparison (``DIR/*.png``).

Rows (DESIGN.md, "Experiments"): E1 baseline (method ``none``; the controller's min-jerk term
W‖q̈ − q̈_prev‖², W = 1e-3, Q = I, R = 1e-6, in every E1 row) and E1 with the MPC of eq. 14;
E2 (i) ``none``, (ii) eq. 19 with N_T = 1.5 s and α/β = 1e5, (iii) eq. 20-21 with the same,
(iv) eq. 20-21 with α/β = 1e3, the floor row (``e2_floor.yaml``: the obstacle never moves);
the alternatives ``linear_ramp``, ``quintic``, ``ruckig``, ``lowpass`` on E1 and E2. Every row
of one experiment runs the same controller; only the smoother differs.

``--quick``: the same rows cut at :data:`QUICK_DURATION` (after the events that matter: E1's
drops at 5 s and 6 s, E2's jumps at 3.8 s and 5.8 s), into ``DIR`` = ``results/quick`` by default.

A progress bar per run in sim seconds; ``--jobs N`` runs N ROS runs at once, each in its own
ROS domain (then one bar over all runs). Ctrl-C stops the running runs cleanly (every process
stopped, their partial bags removed) and keeps what finished: the table and figures are made
from the finished rows; ``--resume`` reuses the finished rows of an earlier invocation made with
the same rows, run length, configuration files and code (a hash of them is kept with each run;
a run during which the code changed is marked failed). A complete run of every row into the
default ``results/`` also writes the table into README.md's results section
(:func:`.report.sync_readme`).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

import yaml

from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.paths import config_path
from smooth_constraint_control.system.run_config import parse_sets

#: α/β of the paper's rows (β = 1): eq. 19 / 20 weights of the obstacle MPC.
PAPER_TABLE_I = {"e2_i": (308.6, 32358.0), "e2_ii": (19.4, 1244.0), "e2_iii": (16.3, 531.0),
                 "e2_iv": (10.2, 339.0)}

#: Controller of every E1 row: the paper's Q = I, R = 1e-6 and the min-jerk term W = 1e-3 (§IV.A).
E1_CONTROLLER = {"min_jerk_weight": 1e-3, "regularization": 1e-6, "weight_position": 1.0,
                 "weight_orientation": 1.0, "weight_force": 1.0}
#: Controller of every E2 row (the same for (i)-(iv), the floor and the alternatives).
E2_CONTROLLER: dict[str, Any] = {}

ALTERNATIVE_METHODS = ("linear_ramp", "quintic", "ruckig", "lowpass")

#: Run length of each scenario with --quick [s]: past the last event that matters.
QUICK_DURATION = {"e1_force.yaml": 6.5, "e2_obstacle.yaml": 6.5, "e2_floor.yaml": 6.5}


@dataclass(frozen=True)
class Row:
    """One run of the main job."""

    key: str            # file-system name: results/bags/<key>
    experiment: str     # "E1" or "E2"
    label: str          # as in the table
    scenario: str       # config/ name of the scenario file
    method: str         # constraint_smoother method
    sets: dict = field(default_factory=dict)   # {"controller": {...}, "smoother": {...}}
    role: str = "paper"  # "baseline", "paper", "floor" or "alternative"

    @property
    def paper(self) -> tuple[float, float] | None:
        """The paper's (max |τ| [N m], max |τ̇| [N m/s]) of this row, if Table I has it."""
        return PAPER_TABLE_I.get(self.key)

    def spec(self) -> dict:
        return asdict(self)


def _e1(key, label, method, role="paper"):
    return Row(key, "E1", label, "e1_force.yaml", method, {"controller": dict(E1_CONTROLLER)}, role)


def _e2(key, label, method, smoother=None, role="paper", scenario="e2_obstacle.yaml"):
    sets = {"controller": dict(E2_CONTROLLER), "smoother": dict(smoother or {})}
    return Row(key, "E2", label, scenario, method, {k: v for k, v in sets.items() if v}, role)


_EQ19 = {"alpha": 1e5, "beta": 1.0, "horizon": 1.5}
ROWS: tuple[Row, ...] = (
    _e1("e1_baseline", "baseline: raw bound + min-jerk term", "none", "baseline"),
    _e1("e1_mpc", "MPC smoothing (eq. 14)", "mpc"),
    _e2("e2_i", "(i) raw bound", "none", role="baseline"),
    _e2("e2_ii", "(ii) eq. 19, α/β = 1e5", "mpc", _EQ19),
    _e2("e2_iii", "(iii) eq. 20-21, α/β = 1e5", "mpc_dynamic", _EQ19),
    _e2("e2_iv", "(iv) eq. 20-21, α/β = 1e3", "mpc_dynamic", {**_EQ19, "alpha": 1e3}),
    _e2("e2_floor", "floor: obstacle never moves", "none", role="floor", scenario="e2_floor.yaml"),
    *(_e1(f"e1_{m}", m, m, "alternative") for m in ALTERNATIVE_METHODS),
    *(_e2(f"e2_{m}", m, m, role="alternative") for m in ALTERNATIVE_METHODS),
)
ROW_BY_KEY = {r.key: r for r in ROWS}


# -- results folder ------------------------------------------------------------------------------
@dataclass
class RunRecord:
    """What ``DIR/runs/<key>.json`` says about one finished (or failed) run."""

    key: str
    spec: dict
    mode: str            # "ros" or "in-process"
    duration: float      # simulated run length [s]
    fingerprint: str
    status: str          # "ok" or "failed"
    data: str            # bag folder (ros) or series .npz (in-process), relative to DIR
    wall_time: float
    problems: list = field(default_factory=list)
    code: str = ""       # code_hash() when the run started

    @property
    def row(self) -> Row:
        return Row(**self.spec)


class Layout:
    """Where the results of one invocation go."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def bag(self, key): return self.root / "bags" / key
    def series(self, key): return self.root / "series" / f"{key}.npz"
    def logs(self, key): return self.root / "logs" / key
    def record(self, key): return self.root / "runs" / f"{key}.json"

    def load_record(self, key) -> RunRecord | None:
        try:
            return RunRecord(**json.loads(self.record(key).read_text()))
        except (OSError, ValueError, TypeError):
            return None

    def save_record(self, rec: RunRecord) -> None:
        path = self.record(rec.key)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(asdict(rec), indent=1))
        tmp.replace(path)

    def clear(self, key) -> None:
        """Remove what an earlier run of ``key`` left (a bag folder must not exist for a new run)."""
        for p in (self.bag(key), self.logs(key)):
            if p.exists():
                shutil.rmtree(p)
        for p in (self.series(key), self.record(key)):
            p.unlink(missing_ok=True)


def scenario_duration(row: Row, quick: bool, duration: float | None = None) -> float:
    """The run length of ``row`` [s]: ``duration`` if given, else the scenario's or its quick cut."""
    if duration is not None:
        return float(duration)
    if quick:
        return QUICK_DURATION[row.scenario]
    return float(yaml.safe_load(config_path(row.scenario).read_text())["duration"])


#: Modules that only read results: a change to them does not change a run.
_ANALYSIS = {"experiments.py", "report.py", "figures.py", "bag_series.py"}


def code_hash() -> str:
    """Hash of the code and model a run executes (the four packages' sources and the URDF)."""
    from smooth_constraint_control.contract.paths import SOURCE_ROOT
    h = hashlib.sha256()
    files = [p for d in ("smooth_constraint_control", "constraint_smoother", "whole_body_controller",
                         "sim_bridge") for p in sorted((SOURCE_ROOT / d).rglob("*.py"))
             if not (d == "smooth_constraint_control" and p.name in _ANALYSIS)]
    for p in files + sorted((SOURCE_ROOT / "urdf").glob("*.urdf")):
        h.update(p.relative_to(SOURCE_ROOT).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def fingerprint(row: Row, mode: str, duration: float, code: str | None = None) -> str:
    """Identity of a run: the row, the mode, the duration, the scenario and node config files and
    the code (so ``--resume`` never reuses a run made by other code or parameters)."""
    h = hashlib.sha256(json.dumps([row.spec(), mode, duration], sort_keys=True).encode())
    for name in (row.scenario, "controller.yaml", "smoother.yaml", "sim_bridge.yaml"):
        h.update(config_path(name).read_bytes())
    h.update((code or code_hash()).encode())
    return h.hexdigest()[:16]


def _set_args(sets: dict) -> list[str]:
    """{"smoother": {"alpha": 1e3}} -> ["--set", "smoother.alpha=1000.0"] (YAML values)."""
    out = []
    for section, values in sets.items():
        for name, value in values.items():
            text = yaml.safe_dump(value, default_flow_style=True).strip()
            text = text.removesuffix("...").strip()
            out += ["--set", f"{section}.{name}={text}"]
    return out


# -- one run ---------------------------------------------------------------------------------------
def run_in_process_row(row: Row, layout: Layout, duration: float, progress: bool) -> RunRecord:
    """One row in one process; its series saved to ``DIR/series/<key>.npz``."""
    from .series import from_record
    from smooth_constraint_control.system.closed_loop import run_in_process

    layout.clear(row.key)
    t0 = time.monotonic()
    code = code_hash()
    record = run_in_process(row.scenario, method=row.method, sets=row.sets, progress=progress,
                            duration=duration)
    path = from_record(record).save(layout.series(row.key))
    problems = [] if code_hash() == code else ["the code changed during the run: rerun it"]
    rec = RunRecord(row.key, row.spec(), "in-process", duration,
                    fingerprint(row, "in-process", duration, code), "failed" if problems else "ok",
                    str(path.relative_to(layout.root)), time.monotonic() - t0, problems, code)
    layout.save_record(rec)
    return rec


def ros_command(row: Row, layout: Layout, duration: float, progress: bool) -> list[str]:
    """The ``smooth_constraint_control.system.run`` command line of one row."""
    cmd = [sys.executable, "-m", "smooth_constraint_control.system.run", "--scenario",
           str(config_path(row.scenario)), "--method", row.method, "--duration", f"{duration:g}",
           "--bag", str(layout.bag(row.key)), "--logs", str(layout.logs(row.key))]
    cmd += _set_args(row.sets)
    if progress:
        cmd.append("--progress")
    return cmd


@dataclass
class _Running:
    row: Row
    popen: subprocess.Popen
    started: float
    duration: float
    output: Path
    code: str


def _domain_ids(n: int) -> list[str]:
    """A ROS domain per parallel run: the inherited one first, then others (101-232, LOCALHOST)."""
    base = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    ids = [base]
    k = 1
    while len(ids) < n:
        cand = 101 + (base * 7 + 37 * k) % 132
        if cand not in ids:
            ids.append(cand)
        k += 1
    return [str(i) for i in ids]


def _start_ros(row: Row, layout: Layout, duration: float, domain: str, progress: bool) -> _Running:
    layout.clear(row.key)
    code = code_hash()
    layout.logs(row.key).mkdir(parents=True, exist_ok=True)
    out = layout.logs(row.key) / "run.out"
    env = dict(os.environ, ROS_DOMAIN_ID=domain)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    with open(out, "w") as fh:
        # own session: a terminal's Ctrl-C reaches this process only, which then stops each
        # launcher once (a second SIGINT would cut its orderly shutdown short)
        popen = subprocess.Popen(ros_command(row, layout, duration, progress), env=env, stdout=fh,
                                 stderr=None if progress else subprocess.STDOUT,
                                 start_new_session=True)
    return _Running(row, popen, time.monotonic(), duration, out, code)


def _finish_ros(r: _Running, layout: Layout) -> RunRecord:
    rc = r.popen.returncode
    text = r.output.read_text(errors="replace") if r.output.exists() else ""
    problems = [line for line in text.splitlines() if line.startswith("error:")]
    if rc != 0 and not problems:
        problems = [f"run exited with {rc} (see {r.output})"]
    if code_hash() != r.code:   # the nodes may have loaded either version
        problems.append("the code changed during the run: rerun it")
    bag = layout.bag(r.row.key)
    rec = RunRecord(r.row.key, r.row.spec(), "ros", r.duration,
                    fingerprint(r.row, "ros", r.duration, r.code),
                    "ok" if rc == 0 and bag.is_dir() and not problems else "failed",
                    str(bag.relative_to(layout.root)), time.monotonic() - r.started, problems, r.code)
    layout.save_record(rec)
    return rec


def _interrupt(running: list[_Running], layout: Layout) -> None:
    """Stop the runs in progress (SIGINT: the launcher stops its nodes, the recorder last) and
    remove what they left: a partial run is not a result."""
    for r in running:
        if r.popen.poll() is None:
            r.popen.send_signal(signal.SIGINT)
    for r in running:
        try:
            r.popen.wait(60)
        except subprocess.TimeoutExpired:
            r.popen.kill()
            r.popen.wait(10)
        layout.clear(r.row.key)


def _quiet_worker() -> None:
    """Worker processes leave Ctrl-C to the main process (which cancels their work)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _cache_series(record: RunRecord, root: str) -> str:
    """Read a finished run's bag into its series cache (so the report does not wait for it)."""
    from .report import load_series
    try:
        load_series(record, Path(root))
    except Exception as exc:  # noqa: BLE001 - the report reads the bag again and reports why
        return f"{record.key}: {type(exc).__name__}: {exc}"
    return ""


def run_ros_rows(rows: Sequence[tuple[Row, float]], layout: Layout, jobs: int = 1,
                 progress: bool = True) -> list[RunRecord]:
    """Run rows over ROS, ``jobs`` at a time (each in its own ROS domain); each finished bag is
    read into its series cache in a background process while the next runs go on."""
    from concurrent.futures import ProcessPoolExecutor
    from tqdm import tqdm

    jobs = max(1, min(jobs, len(rows)))
    domains = _domain_ids(jobs)
    pending = list(rows)
    running: list[_Running] = []
    free = list(domains)
    slot_of: dict[int, str] = {}
    done: list[RunRecord] = []
    per_run_bars = progress and jobs == 1
    reader = ProcessPoolExecutor(max_workers=1, initializer=_quiet_worker)
    reading = []
    bar = None
    if progress and not per_run_bars:
        bar = tqdm(total=round(sum(d for _, d in rows), 3), unit="sim s", desc="runs",
                   bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} sim s "
                              "[{elapsed}<{remaining}]")
    try:
        while pending or running:
            while pending and free:
                row, duration = pending.pop(0)
                domain = free.pop(0)
                r = _start_ros(row, layout, duration, domain, per_run_bars)
                slot_of[id(r)] = domain
                running.append(r)
            time.sleep(0.2)
            for r in [r for r in running if r.popen.poll() is not None]:
                running.remove(r)
                free.append(slot_of.pop(id(r)))
                rec = _finish_ros(r, layout)
                done.append(rec)
                if rec.status == "ok":
                    reading.append(reader.submit(_cache_series, rec, str(layout.root)))
                if bar is not None:
                    bar.update(r.duration)
                _say(f"{rec.key}: {rec.status} ({rec.wall_time:.0f} s wall)"
                     + (f": {'; '.join(rec.problems)}" if rec.problems else ""), bar)
        for f in reading:
            f.result()
    except KeyboardInterrupt:
        reader.shutdown(wait=False, cancel_futures=True)
        _interrupt(running, layout)
        raise
    finally:
        reader.shutdown(wait=True, cancel_futures=True)
        if bar is not None:
            bar.close()
    return done


def _say(text: str, bar=None) -> None:
    if bar is not None:
        bar.write(text)
    else:
        print(text, file=sys.stderr, flush=True)


# -- the whole job ---------------------------------------------------------------------------------
def with_sets(rows: Sequence[Row], extra: dict) -> list[Row]:
    """The rows with ``--set`` overrides on top of their own (a sweep over one parameter)."""
    if not extra:
        return list(rows)
    out = []
    for r in rows:
        sets = {sec: dict(vals) for sec, vals in r.sets.items()}
        for sec, vals in extra.items():
            sets.setdefault(sec, {}).update(vals)
        out.append(Row(r.key, r.experiment, r.label, r.scenario, r.method, sets, r.role))
    return out


def select_rows(names: str | None) -> list[Row]:
    """Rows by key (comma separated; a prefix like ``e2`` selects every E2 row); all if None."""
    if not names:
        return list(ROWS)
    out = []
    for name in [n.strip() for n in names.split(",") if n.strip()]:
        hit = [r for r in ROWS if r.key == name] or [r for r in ROWS if r.key.startswith(name)]
        if not hit:
            raise ConfigError(f"--rows {name!r}: no such row (rows: {', '.join(ROW_BY_KEY)})")
        out += [r for r in hit if r not in out]
    return out


def run_rows(rows: Sequence[Row], results: str | Path, *, in_process: bool = False,
             quick: bool = False, jobs: int = 1, resume: bool = False,
             progress: bool = True, duration: float | None = None) -> tuple[list[RunRecord], bool]:
    """Run the rows (or reuse finished identical ones with ``resume``); (records, interrupted).

    On Ctrl-C the runs in progress are stopped and removed, the finished ones kept."""
    layout = Layout(results)
    mode = "in-process" if in_process else "ros"
    duration_override = duration
    todo, records = [], {}
    for row in rows:
        duration = scenario_duration(row, quick, duration_override)
        old = layout.load_record(row.key) if resume else None
        if (old is not None and old.status == "ok" and old.mode == mode
                and old.fingerprint == fingerprint(row, mode, duration)
                and (layout.root / old.data).exists()):
            records[row.key] = old
            _say(f"{row.key}: kept from an earlier run ({old.data})")
        else:
            todo.append((row, duration))
    interrupted = False
    try:
        if in_process:
            for row, duration in todo:
                rec = run_in_process_row(row, layout, duration, progress)
                records[row.key] = rec
                _say(f"{rec.key}: {rec.status} ({rec.wall_time:.0f} s wall)")
        else:
            for rec in run_ros_rows(todo, layout, jobs, progress):
                records[rec.key] = rec
    except KeyboardInterrupt:
        interrupted = True
        if in_process:
            for row, _ in todo:
                if row.key not in records:
                    layout.clear(row.key)
        # records of the runs that finished before Ctrl-C are on disk: collect them
        for row, _ in todo:
            rec = layout.load_record(row.key)
            if rec is not None and row.key not in records:
                records[row.key] = rec
    ordered = [records[r.key] for r in rows if r.key in records]
    return ordered, interrupted


def main(argv: Sequence[str] | None = None) -> int:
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
    parser.add_argument("--jobs", type=int, default=1, help="ROS runs at once (own ROS domain each)")
    parser.add_argument("--resume", action="store_true",
                        help="keep finished runs of an earlier invocation with the same code and parameters")
    parser.add_argument("--report-only", action="store_true",
                        help="run nothing: table, metrics and figures of the runs already in DIR")
    parser.add_argument("--no-figures", action="store_true", help="table and metrics only")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    results = Path(args.results or ("results/quick" if args.quick else "results"))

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
                                            progress=not args.no_progress, duration=args.duration)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    if interrupted:
        print(f"interrupted: {len(records)} finished run(s) kept in {results}; "
              "--resume continues", file=sys.stderr)
    from . import report
    try:
        analysis = report.write_report(results, records, quick=args.quick)
        if not args.no_figures:
            from . import figures
            for path in figures.make_figures(results, analysis):
                print(f"figure: {path}")
    except KeyboardInterrupt:
        print("interrupted while writing the report", file=sys.stderr)
        return 130
    print(f"table: {results / 'table.md'}")
    print(f"metrics: {results / 'metrics.json'}")
    failed = [r.key for r in records if r.status != "ok"]
    complete = (not interrupted and not failed and not args.quick and args.duration is None
                and not args.set and len(records) == len(ROWS))
    if complete and args.results is None:   # the full job into results/: README shows this table
        from smooth_constraint_control.contract.paths import SOURCE_ROOT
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
