"""The report of the main job: ``table.md`` and ``metrics.json`` from the finished runs, and the
results, tests and study sections of README.md.

:func:`write_report` writes ``table.md`` (Table I's layout with the paper's numbers as a reference
row, the ratio to the floor row and the 1000 N m/s per-joint yardstick; E1; the alternatives;
the targets of the main job, each with its measured value) and ``metrics.json``. Where a
``metrics.json`` is there already with the same rows, code and parameters and every number within
:data:`AGREEMENT_ABS` + :data:`AGREEMENT_REL` · |value| of the new ones, it and ``table.md`` are
kept as they are (what is committed is
what any machine reproduces; the new numbers, to the last digit, go to :data:`MACHINE_METRICS`,
which is not committed).

    python -m smooth_constraint_control.study.report --readme results
    python -m smooth_constraint_control.study.report --check results   # complete, made by this code?
    python -m smooth_constraint_control.study.report --readme-study [results/study.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Sequence

import numpy as np

from smooth_constraint_control.contract.paths import SOURCE_ROOT

from .layout import code_hash
from .analysis import T_START, TAU_DOT_YARDSTICK, RunAnalysis, analyse_all
from .rows import PAPER_TABLE_I, ROWS, scenario_duration
from . import study_stats
from .table import render_table, render_timing
from .targets import targets

#: How far a rerun's number may be from the committed one for the committed file to stand:
#: |a - b| ≤ AGREEMENT_ABS + AGREEMENT_REL · max(|a|, |b|), in the metric's own unit. On one machine
#: a run is bit-identical under every BLAS kernel, NumPy dispatch level and numba target
#: (test_portable_numerics.py); what may still differ between machines is the C library's
#: sin/cos/exp, which Pinocchio and MuJoCo call: with glibc's variants for a CPU without FMA
#: (GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX512F,-AVX2,-FMA,-AVX) the torques moved by 1.8e-11 N m and
#: the main job's metrics (in process, all 20 rows) by at most 1.8e-9 in absolute value.
AGREEMENT_ABS, AGREEMENT_REL = 1e-6, 1e-9
#: This machine's metrics, every digit (not committed): written by every report.
MACHINE_METRICS = "metrics.this_machine.json"


def write_report(results: str | Path, records: Sequence, *, quick: bool = False,
                 jobs: int | None = None, say=print) -> dict[str, RunAnalysis]:
    """Analyse the finished runs; write ``table.md`` and ``metrics.json`` (or keep them: module
    docstring) and :data:`MACHINE_METRICS`; return the analyses."""
    root = Path(results)
    root.mkdir(parents=True, exist_ok=True)
    an = analyse_all(list(records), root, jobs)
    modes = sorted({r.mode for r in records}) or ["ros"]
    durations = {}
    for r in records:
        durations[r.row.scenario.removesuffix(".yaml")] = r.duration
    (root / "timing.md").write_text(render_timing(an))
    timing = {k: {"wall_time": a.record.wall_time,
                  **{n: a.metrics.get(n) for n in WALL_CLOCK}} for k, a in an.items()}
    (root / "timing.json").write_text(json.dumps(timing, indent=1, default=_json_default) + "\n")
    doc = {"mode": modes[0], "quick": quick, "t_start": T_START,
           "yardstick_tau_dot": TAU_DOT_YARDSTICK,
           "paper_table_i": {k: {"max_abs_tau": v[0], "max_abs_tau_dot": v[1]}
                             for k, v in PAPER_TABLE_I.items()},
           "rows": {k: {"spec": a.record.spec, "mode": a.record.mode, "duration": a.record.duration,
                        "code": a.record.code, "status": a.record.status, "data": a.record.data,
                        "error": a.error,
                        "metrics": {n: v for n, v in a.metrics.items() if n not in WALL_CLOCK}}
                    for k, a in an.items()},
           "targets": [t.to_dict() for t in targets(an)]}
    text = json.dumps(doc, indent=1, default=_json_default) + "\n"
    (root / MACHINE_METRICS).write_text(text)
    kept = _agreement_with(root / "metrics.json", json.loads(text))
    if kept is not None and (root / "table.md").exists():
        worst, where = kept
        say(f"metrics.json and table.md kept: every number agrees with theirs (largest "
            f"difference {worst:.1e}{' in ' + where if where else ''}); this machine's digits "
            f"in {root / MACHINE_METRICS}")
        return an
    (root / "table.md").write_text(render_table(an, mode=modes[0], quick=quick,
                                                durations=durations) + "\n")
    (root / "metrics.json").write_text(text)
    return an


def _agreement_with(path: Path, new: dict) -> tuple[float, str] | None:
    """(largest difference, where) if the document at ``path`` has the structure, texts and
    counts of ``new`` and every number agrees (:data:`AGREEMENT_ABS`, :data:`AGREEMENT_REL`);
    else None."""
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    found = largest_difference(old, new)
    return (found[1], found[2]) if found is not None and found[0] <= 1.0 else None


def largest_difference(a, b, where: str = "") -> tuple[float, float, str] | None:
    """(largest |a - b| / (AGREEMENT_ABS + AGREEMENT_REL max(|a|, |b|)) over two JSON values'
    floats, that |a - b|, its path); None if anything else differs: keys, lengths, texts,
    booleans, integers (counts), a NaN or an inf against a number."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return None
        items = [(a[k], b[k], f"{where}.{k}" if where else k) for k in a]
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return None
        items = [(x, y, f"{where}[{i}]") for i, (x, y) in enumerate(zip(a, b))]
    elif isinstance(a, float) or isinstance(b, float):
        if isinstance(a, bool) or isinstance(b, bool) or not isinstance(a, (int, float)) \
                or not isinstance(b, (int, float)):
            return None
        if a == b or (a != a and b != b):
            return 0.0, 0.0, ""
        if not (np.isfinite(a) and np.isfinite(b)):
            return None
        diff = abs(a - b)
        return diff / (AGREEMENT_ABS + AGREEMENT_REL * max(abs(a), abs(b))), diff, where
    else:
        return (0.0, 0.0, "") if a == b and type(a) is type(b) else None
    worst = (0.0, 0.0, "")
    for x, y, w in items:
        d = largest_difference(x, y, w)
        if d is None:
            return None
        worst = max(worst, d, key=lambda v: v[0])
    return worst


#: Metrics that depend on the machine, not on the loop's numbers: written to ``timing.json`` (not
#: committed), so that ``metrics.json`` of a rerun with the same code is the same file.
WALL_CLOCK = ("controller_solve", "smoother_solve", "controller_solve_sampled")


def _json_default(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(type(v).__name__)


README_BEGIN = "<!-- results: generated from results/table.md by `python -m smooth_constraint_control.study.report --readme` -->"


README_END = "<!-- end of results -->"
TESTS_BEGIN = ("<!-- tests: generated from results/tests.this_machine.json by "
               "`python -m smooth_constraint_control.study.report --readme-tests` -->")
TESTS_END = "<!-- end of tests -->"


STUDY_BEGIN = ("<!-- study: generated from results/study.json by "
               "`python -m smooth_constraint_control.study.report --readme-study` -->")
STUDY_END = "<!-- end of study -->"


def study_section(doc: dict) -> str:
    """README's study table (:func:`.study_stats.markdown`) with the line that says what made it."""
    return (f"{study_stats.markdown(doc['summary'])} Made by `make study` (seed {doc['seed']}, "
            f"{doc['engine']}; code {doc['code'][:12]}).")


def sync_readme_study(study_json: str | Path, readme: str | Path) -> bool:
    """Put :func:`study_section` of ``study_json`` between README's study markers; True if changed."""
    return _sync_section(readme, STUDY_BEGIN, STUDY_END,
                         study_section(json.loads(Path(study_json).read_text())))


def tests_section(run: dict) -> str:
    """README's line on the last whole-suite test run (test/conftest.py records it)."""
    minutes, seconds = divmod(round(run["wall_time"]), 60)
    load = run["load_average"]
    counts = ", ".join(f"{run[k]} {k}" for k in ("passed", "failed", "skipped", "error") if run.get(k))
    return (f"The last full `make test` here: {counts} of {run['collected']} in {minutes} min "
            f"{seconds:02d} s ({run['date']}, commit {run['commit'] or '?'}; {run['cpus']} × "
            f"{run['cpu']}; load average {load['start'][0]:.1f} at the start, {load['end'][0]:.1f} "
            f"at the end).")


def _replace_between(text: str, begin: str, end: str, body: str, where: str) -> str:
    if begin not in text or end not in text:
        raise ValueError(f"{where}: no markers ({begin!r} ... {end!r})")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{body}\n{end}{tail}"


def _sync_section(readme: str | Path, begin: str, end: str, body: str) -> bool:
    """Put ``body`` between README's ``begin`` and ``end`` markers; True if it changed."""
    text = Path(readme).read_text()
    new = _replace_between(text, begin, end, body, str(readme))
    if new != text:
        Path(readme).write_text(new)
    return new != text


def sync_readme_tests(run_json: str | Path, readme: str | Path) -> bool:
    """Put :func:`tests_section` of ``run_json`` between README's test markers; True if changed."""
    return _sync_section(readme, TESTS_BEGIN, TESTS_END,
                         tests_section(json.loads(Path(run_json).read_text())))


def readme_tables(table_md: str) -> str:
    """What README shows of ``table.md``: its first paragraph and the main table of each section
    whose title starts with "Table I" (Table I itself, Table I's E2 on the Panda), one level
    below the README's section; the rest (per-joint tables, E1, the methods, the late approach)
    stays in results/table.md."""
    text = table_md.split("\n", 1)[1].strip()                   # drop the "# Results" title
    sections = text.split("\n## ")
    out = [sections[0].strip()]
    for sec in sections[1:]:
        title, _, rest = sec.partition("\n")
        if not title.startswith("Table I"):
            continue
        table = rest.strip().split("\n\n", 1)[0]
        out.append(f"### {title}\n\n{table}")
    out.append("The per-joint values, E1, the late approach, the methods and the targets: "
               "[results/table.md](results/table.md).")
    return "\n\n".join(out)


def sync_readme(table: str | Path, readme: str | Path) -> bool:
    """Put :func:`readme_tables` of ``table`` between the README's result markers; True if the
    README changed. ValueError if the README has no markers."""
    text = Path(readme).read_text()
    body = readme_tables(Path(table).read_text())
    new = _replace_between(text, README_BEGIN, README_END, body, str(readme))
    if new != text:
        Path(readme).write_text(new)
        return True
    return False


def stale_rows(metrics_json: str | Path) -> dict[str, str]:
    """{row: its code hash} of the rows of ``metrics.json`` not made by the code as it is now
    (``layout.code_hash``: the sources of the four packages and the URDF, the study left out)."""
    doc = json.loads(Path(metrics_json).read_text())
    now = code_hash()
    return {k: r.get("code", "") for k, r in doc["rows"].items() if r.get("code", "") != now}


def incomplete(metrics_json: str | Path) -> list[str]:
    """Why ``metrics.json`` is not the whole main job, one reason per row (missing, failed, run
    with other parameters or another run length) or for the file (``--quick``); empty if it is."""
    doc = json.loads(Path(metrics_json).read_text())
    why = ["made with --quick"] if doc.get("quick") else []
    for row in ROWS:
        got = doc["rows"].get(row.key)
        if got is None:
            why.append(f"{row.key}: missing")
        elif got.get("status") != "ok":
            why.append(f"{row.key}: {got.get('status')}")
        elif got.get("spec") != row.spec():
            why.append(f"{row.key}: made with other parameters ({got.get('spec')})")
        elif got.get("duration") != scenario_duration(row, quick=False):
            why.append(f"{row.key}: {got.get('duration')} s, not the scenario's "
                       f"{scenario_duration(row, quick=False)} s")
    return why


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Results table tools of the main job")
    parser.add_argument("--readme", metavar="RESULTS", default=None,
                        help="copy RESULTS/table.md into README.md's results section")
    parser.add_argument("--readme-tests", metavar="RUN_JSON", nargs="?", default=None,
                        const="results/tests.this_machine.json",
                        help="write README.md's tests line from the last whole-suite test run "
                             "(default results/tests.this_machine.json, written by make test)")
    parser.add_argument("--readme-study", metavar="STUDY_JSON", nargs="?", default=None,
                        const="results/study.json",
                        help="write README.md's study table from a study (default "
                             "results/study.json, written by make study)")
    parser.add_argument("--check", metavar="RESULTS", default=None,
                        help="exit 1 unless RESULTS/metrics.json holds every row of the main job, "
                             "each made by this checkout's code")
    args = parser.parse_args(argv)
    if args.check:
        path = Path(args.check) / "metrics.json"
        if not path.is_file():
            print(f"{path}: no such file (make demo writes it)")
            return 1
        stale, missing = stale_rows(path), incomplete(path)
        for why in missing:
            print(f"{path}: {why}")
        if stale:
            print(f"{len(stale)} row(s) of {path} made by other code than this checkout's "
                  f"({code_hash()[:12]}): {', '.join(sorted(stale))}; rerun make demo")
        if stale or missing:
            return 1
        print(f"{path}: all {len(ROWS)} rows of the main job, each made by this code "
              f"({code_hash()[:12]})")
    if args.readme:
        changed = sync_readme(Path(args.readme) / "table.md", SOURCE_ROOT / "README.md")
        print("README.md results section " + ("updated" if changed else "already up to date"))
    for source, sync, what in ((args.readme_tests, sync_readme_tests, "tests line"),
                               (args.readme_study, sync_readme_study, "study table")):
        if not source:
            continue
        try:
            changed = sync(source, SOURCE_ROOT / "README.md")
        except (OSError, ValueError, KeyError) as exc:
            print(f"README.md {what} not written: {exc}")
            return 1
        print(f"README.md {what} " + ("updated" if changed else "already up to date"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
