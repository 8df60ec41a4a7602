"""The results table of the main job (``table.md``): Table I, E1, the methods, the targets."""

from __future__ import annotations

import math
from typing import Sequence

from .analysis import T_START, TAU_DOT_YARDSTICK, RunAnalysis
from .rows import E2_TABLES, PAPER_TABLE_I, ROMAN, TABLE_I, E2Table
from .targets import metric as _m, short_name as _short, targets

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


def _paper(key: str, i: int):
    """The paper's Table I value of a row (its roman numeral) in any E2 table; None otherwise."""
    tail = key.split("_", 1)[-1]
    return PAPER_TABLE_I[f"e2_{tail}"][i] if tail in ROMAN else None


def _table_e2_body(an: dict[str, RunAnalysis], table: E2Table, have: list[str]) -> list[list[str]]:
    i_key, floor_key = table.keys[0], table.keys[-1]
    floor = _m(an, floor_key, "max_abs_tau_dot")
    base = _m(an, i_key, "max_abs_tau_dot")
    paper_i = PAPER_TABLE_I["e2_i"][1]
    rows = [
        ["max |τ| [N m]", *(_f(_m(an, k, "max_abs_tau")) for k in have)],
        ["max |τ| [N m], paper", *(_f(_paper(k, 0)) for k in have)],
        ["max |τ − g(q)| [N m]", *(_f(_m(an, k, "max_abs_tau_minus_g")) for k in have)],
        ["max |τ̇| [N m/s]", *(_f(_m(an, k, "max_abs_tau_dot"), "{:.0f}") for k in have)],
        ["max |τ̇| [N m/s], paper", *(_f(_paper(k, 1), "{:.0f}") for k in have)],
        ["t of max |τ̇| [s]", *(_f(_m(an, k, "peak_tau_dot_time"), "{:.3f}") for k in have)],
        ["max |τ̇| / floor", *(_f(_m(an, k, "max_abs_tau_dot") / floor, "{:.0f}")
                                 if floor else "—" for k in have)],
        ["(i) / row", *(_f(base / _m(an, k, "max_abs_tau_dot"), "{:.1f}") if base else "—"
                        for k in have)],
        ["(i) / row, paper", *(_f(paper_i / _paper(k, 1), "{:.1f}") if _paper(k, 1) else "—"
                               for k in have)],
        [f"joints above {TAU_DOT_YARDSTICK:g} N m/s", *(str(_m(an, k, "joints_over_yardstick"))
                                                        for k in have)],
        ["min distance to the real obstacle [mm]", *(_mm(_m(an, k, "min_obstacle_distance"),
                                                          "{:+.1f}") for k in have)],
        ["smoothed − real obstacle, mean / max [mm]", *(_gap(an, k, "obstacle", 1000.0)
                                                        for k in have)],
        ["RMS tracking error [mm]", *(_mm(_m(an, k, "rms_tracking_error")) for k in have)],
        ["QP failures / slack / safe", *(_qp(an[k].metrics) for k in have)],
    ]
    return rows if table.paper else [r for r in rows if not r[0].endswith(", paper")]


def _per_joint(an: dict[str, RunAnalysis], have: list[str], name: str, fmt: str) -> list[str]:
    n = len(an[have[0]].metrics[name])
    return _table(["row", *(f"j{j + 1}" for j in range(n))],
                  [[_short(k), *(fmt.format(v) for v in an[k].metrics[name])] for k in have])


def _table_e2(an: dict[str, RunAnalysis], table: E2Table) -> list[str]:
    """One E2 table (Table I's layout) with the paper's numbers (its own robot's table: without),
    the floor ratio, per joint."""
    have = [k for k in table.keys if k in an and an[k].metrics]
    if not have:
        return []
    lines = [f"## {table.title} (`{table.scenario}`)", ""]
    lines += _table(["", *(_short(k) for k in have)], _table_e2_body(an, table, have)) + [""]
    lines += [f"Per joint max |τ̇| [N m/s] (yardstick: {TAU_DOT_YARDSTICK:g} N m/s per joint, the "
              "torque-rate limit of a current torque-controlled arm):", ""]
    lines += _per_joint(an, have, "max_abs_tau_dot_per_joint", "{:.0f}") + [""]
    if all(an[k].metrics.get("max_abs_tau_minus_g_per_joint") for k in have):
        lines += ["Per joint max |τ − g(q)| [N m] (the torque beyond the gravity load of the "
                  "recorded pose):", ""]
        lines += _per_joint(an, have, "max_abs_tau_minus_g_per_joint", "{:.1f}") + [""]
    return lines


def _gap(an: dict[str, RunAnalysis], key: str, kind: str, scale: float) -> str:
    mean, top = _m(an, key, f"{kind}_gap_mean"), _m(an, key, f"{kind}_gap_max")
    if mean is None or top is None:
        return "—"
    return f"{mean * scale:.1f} / {top * scale:.1f}"


def _table_e1(an: dict[str, RunAnalysis]) -> list[str]:
    """E1 (Fig. 9-10): baseline against MPC."""
    lines: list[str] = []
    e1 = [k for k in ("e1_baseline", "e1_mpc") if k in an and an[k].metrics]
    if e1:
        lines += ["## E1: force limit (Fig. 9-10)", ""]
        base = _m(an, "e1_baseline", "max_abs_tau_dot")
        body = [
            ["max |τ| [N m]", *(_f(_m(an, k, "max_abs_tau")) for k in e1)],
            ["max |τ − g(q)| [N m]", *(_f(_m(an, k, "max_abs_tau_minus_g")) for k in e1)],
            ["max |τ̇| [N m/s]", *(_f(_m(an, k, "max_abs_tau_dot"), "{:.1f}") for k in e1)],
            ["baseline / row", *(_f(base / _m(an, k, "max_abs_tau_dot"), "{:.1f}") if base else "—"
                                 for k in e1)],
            [f"joints above {TAU_DOT_YARDSTICK:g} N m/s", *(str(_m(an, k, "joints_over_yardstick"))
                                                            for k in e1)],
            ["max contact force above f_max [N]", *(_f(_m(an, k, "max_force_above_fmax"), "{:+.3f}")
                                                     for k in e1)],
            ["f_max − f̄, mean / max [N]", *(_gap(an, k, "force", 1.0) for k in e1)],
            ["RMS tangential position error [mm]", *(_mm(_m(an, k, "rms_tracking_error"), "{:.3f}")
                                                      for k in e1)],
            ["QP failures / slack / safe", *(_qp(an[k].metrics) for k in e1)],
        ]
        lines += _table(["", *(_short(k) for k in e1)], body) + [""]
    return lines


def _table_methods(an: dict[str, RunAnalysis]) -> list[str]:
    """Every method's torque rate against its violation."""
    lines: list[str] = []
    alt_rows = []
    for exp, ref_keys in (("E1", ("e1_baseline", "e1_mpc")), ("E2", TABLE_I.keys[:4])):
        for k in [*ref_keys, *(f"{exp.lower()}_{m}" for m in
                               ("linear_ramp", "quintic", "ruckig", "lowpass"))]:
            a = an.get(k)
            if a is None or not a.metrics:
                continue
            m = a.metrics
            viol = (f"{m['max_force_above_fmax']:+.3f} N above f_max" if exp == "E1"
                    else f"{m['min_obstacle_distance'] * 1000:+.1f} mm min distance")
            alt_rows.append([exp, a.row.method if a.row.role == "alternative" else _short(k),
                             f"{m['max_abs_tau']:.1f}", _f(m.get("max_abs_tau_minus_g")),
                             f"{m['max_abs_tau_dot']:.0f}", viol,
                             f"{m['rms_tracking_error'] * 1000:.1f}"])
    if alt_rows:
        lines += ["## Methods: the paper's MPC and the alternatives", "",
                  "Violation: E1, the measured contact force above the original f_max (≤ 0: never "
                  "above); E2 (Table I's scenario), the minimum signed distance to the real "
                  "obstacle (< 0: penetration).", ""]
        lines += _table(["experiment", "method", "max |τ| [N m]", "max |τ − g(q)| [N m]",
                         "max |τ̇| [N m/s]", "violation", "RMS error [mm]"], alt_rows) + [""]
    return lines


def _targets(an: dict[str, RunAnalysis]) -> list[str]:
    """The targets, each with what was measured."""
    return ["## Targets", "",
            *_table(["target", "measured", "met"],
                    [[t.name, t.measured, {True: "yes", False: "**no**", None: "—"}[t.ok]]
                     for t in targets(an)]), ""]


def _notes(an: dict[str, RunAnalysis]) -> list[str]:
    """Lockstep misses, mixed code versions, failed runs."""
    lines: list[str] = []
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
    failed = [a for a in an.values() if a.error]
    if failed:
        lines += ["## Failed runs", ""] + [f"- {a.key}: {a.error}" for a in failed] + [""]
    return lines


def render_table(an: dict[str, RunAnalysis], *, mode: str, quick: bool, durations: dict) -> str:
    """``table.md``."""
    how = "over ROS in lockstep, recorded to rosbag2/MCAP bags" if mode == "ros" else \
        "in one process (closed_loop.run_in_process), same loop as over ROS"
    lines = ["# Results", "",
             f"Measured {how}; {'quick variant: ' if quick else ''}runs of "
             + ", ".join(f"{k} {v:g} s" for k, v in sorted(durations.items()))
             + f". Every metric is computed from the recorded series over t ≥ {T_START:g} s "
             "(smooth_constraint_control/study/analysis.py). τ̇ = first difference of the commanded "
             "torque / dt (dt = 1 ms); g(q) = the gravity torques of the recorded pose. Solve "
             "times, which depend on the machine, are in `timing.md`.", ""]
    lines += _table_e2(an, TABLE_I) + _targets(an)
    for table in E2_TABLES[1:]:
        lines += _table_e2(an, table)
    for part in (_table_e1, _table_methods, _notes):
        lines += part(an)
    return "\n".join(lines)


def render_timing(an: dict[str, RunAnalysis]) -> str:
    """``timing.md``: what depends on the machine (wall time, solve times), kept out of the table."""
    rows = [[k, f"{a.record.wall_time:.0f} s", _timing(a.metrics.get("controller_solve")),
             _timing(a.metrics.get("smoother_solve"))] for k, a in an.items() if a.metrics]
    return "\n".join(["# Timing of the main job's runs", "",
                      "Wall-clock values of the last `make demo` on this machine (not committed: "
                      "they change from run to run). The controller's solve time over ROS comes "
                      "from its diagnostics (one tick in ten); the smoother node publishes no "
                      "timing, so its step time is only measured in process.", "",
                      *_table(["row", "wall time", "controller solve median / p99",
                               "smoother step median / p99"], rows), ""])
