"""Running the rows of the main job: over ROS in lockstep (the launcher, one process per row,
``--jobs`` at once in their own ROS domains) or in one process (``system.closed_loop``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import yaml
from tqdm import tqdm

from smooth_constraint_control.contract.paths import config_path
from smooth_constraint_control.system.closed_loop import run_in_process

from .analysis import load_series
from .layout import Layout, RunRecord, code_hash, fingerprint, quiet_worker
from .rows import Row, scenario_duration
from .series import from_record

def _set_args(sets: dict) -> list[str]:
    """{"smoother": {"alpha": 1e3}} -> ["--set", "smoother.alpha=1000.0"] (YAML values)."""
    out = []
    for section, values in sets.items():
        for name, value in values.items():
            text = yaml.safe_dump(value, default_flow_style=True).strip()
            text = text.removesuffix("...").strip()
            out += ["--set", f"{section}.{name}={text}"]
    return out


def run_in_process_row(row: Row, layout: Layout, duration: float, progress: bool) -> RunRecord:
    """One row in one process; its series saved to ``DIR/series/<key>.npz``."""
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


def ros_command(row: Row, layout: Layout, duration: float, progress: bool,
                composed: bool = False) -> list[str]:
    """The ``smooth_constraint_control.system.run`` command line of one row (``composed``: the
    nodes in one process; the same bag)."""
    cmd = [sys.executable, "-m", "smooth_constraint_control.system.run", "--scenario",
           str(config_path(row.scenario)), "--method", row.method, "--duration", f"{duration:g}",
           "--bag", str(layout.bag(row.key)), "--logs", str(layout.logs(row.key))]
    cmd += _set_args(row.sets) + (["--composed"] if composed else [])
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


def _start_ros(row: Row, layout: Layout, duration: float, domain: str, progress: bool,
               composed: bool = False) -> _Running:
    layout.clear(row.key)
    code = code_hash()
    layout.logs(row.key).mkdir(parents=True, exist_ok=True)
    out = layout.logs(row.key) / "run.out"
    env = dict(os.environ, ROS_DOMAIN_ID=domain)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    with open(out, "w") as fh:
        # own session: a terminal's Ctrl-C reaches this process only, which then stops each
        # launcher once (a second SIGINT would cut its orderly shutdown short)
        popen = subprocess.Popen(ros_command(row, layout, duration, progress, composed), env=env, stdout=fh,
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


def _cache_series(record: RunRecord, root: str) -> str:
    """Read a finished run's bag into its series cache (so the report does not wait for it)."""
    try:
        load_series(record, Path(root))
    except Exception as exc:  # noqa: BLE001 - the report reads the bag again and reports why
        return f"{record.key}: {type(exc).__name__}: {exc}"
    return ""


def _announce(n: int, total: int, row: Row, bar=None) -> None:
    """'run k of N: <row> (<label>; <scenario>, <method>)' above the progress bars."""
    _say(f"run {n} of {total}: {row.key} ({row.label}; {row.scenario}, method {row.method})", bar)


def run_ros_rows(rows: Sequence[tuple[Row, float]], layout: Layout, jobs: int = 1,
                 progress: bool = True, composed: bool = False) -> list[RunRecord]:
    """Run rows over ROS, ``jobs`` at a time (each in its own ROS domain; ``composed``: each run's
    nodes in one process); each finished bag is read into its series cache in a background
    process while the next runs go on."""
    jobs = max(1, min(jobs, len(rows)))
    domains = _domain_ids(jobs)
    pending = list(rows)
    running: list[_Running] = []
    free = list(domains)
    slot_of: dict[int, str] = {}
    done: list[RunRecord] = []
    per_run_bars = progress and jobs == 1
    reader = ProcessPoolExecutor(max_workers=1, initializer=quiet_worker)
    reading = []
    bar = None
    total, started = len(rows), 0
    if progress and not per_run_bars:
        bar = tqdm(total=round(sum(d for _, d in rows), 3), unit="sim s", desc=f"runs 0/{total} done",
                   bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} sim s "
                              "[{elapsed}<{remaining}]")
    try:
        while pending or running:
            while pending and free:
                row, duration = pending.pop(0)
                started += 1
                _announce(started, total, row, bar)
                domain = free.pop(0)
                r = _start_ros(row, layout, duration, domain, per_run_bars, composed)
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
                    bar.set_description_str(f"runs {len(done)}/{total} done")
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


def run_rows(rows: Sequence[Row], results: str | Path, *, in_process: bool = False,
             quick: bool = False, jobs: int = 1, resume: bool = False,
             progress: bool = True, duration: float | None = None,
             composed: bool = False) -> tuple[list[RunRecord], bool]:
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
            for n, (row, duration) in enumerate(todo, 1):
                _announce(n, len(todo), row)
                rec = run_in_process_row(row, layout, duration, progress)
                records[row.key] = rec
                _say(f"{rec.key}: {rec.status} ({rec.wall_time:.0f} s wall)")
        else:
            for rec in run_ros_rows(todo, layout, jobs, progress, composed):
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
