"""The report of the main job: ``table.md`` and ``metrics.json`` from the finished runs, and the
results section of README.md.

:func:`write_report` writes ``table.md`` (Table I's layout with the paper's numbers as a reference
row, the ratio to the floor row and the 1000 N m/s per-joint yardstick; E1; the alternatives;
the targets of the main job, each with its measured value) and ``metrics.json``.

    python -m smooth_constraint_control.study.report --readme results
    python -m smooth_constraint_control.study.report --check results   # made by this code?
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
from .rows import PAPER_TABLE_I
from .table import render_table, render_timing
from .targets import targets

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
    (root / "metrics.json").write_text(json.dumps(doc, indent=1, default=_json_default) + "\n")
    return an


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


def stale_rows(metrics_json: str | Path) -> dict[str, str]:
    """{row: its code hash} of the rows of ``metrics.json`` not made by the code as it is now
    (``layout.code_hash``: the sources of the four packages and the URDF, the study left out)."""
    doc = json.loads(Path(metrics_json).read_text())
    now = code_hash()
    return {k: r.get("code", "") for k, r in doc["rows"].items() if r.get("code", "") != now}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Results table tools of the main job")
    parser.add_argument("--readme", metavar="RESULTS", default=None,
                        help="copy RESULTS/table.md into README.md's results section")
    parser.add_argument("--check", metavar="RESULTS", default=None,
                        help="exit 1 if a row of RESULTS/metrics.json was made by other code")
    args = parser.parse_args(argv)
    if args.check:
        stale = stale_rows(Path(args.check) / "metrics.json")
        if stale:
            print(f"{len(stale)} row(s) of {args.check}/metrics.json made by other code than "
                  f"this checkout's ({code_hash()[:12]}): {', '.join(sorted(stale))}; rerun make demo")
            return 1
        print(f"every row of {args.check}/metrics.json was made by this code ({code_hash()[:12]})")
    if args.readme:
        changed = sync_readme(Path(args.readme) / "table.md", SOURCE_ROOT / "README.md")
        print("README.md results section " + ("updated" if changed else "already up to date"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
