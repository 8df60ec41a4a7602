"""The results table of the main job (``table.md``): Table I, E1, the methods, the targets."""

from __future__ import annotations

import math
from typing import Sequence

from .analysis import T_START, TAU_DOT_YARDSTICK, RunAnalysis
from .rows import PAPER_TABLE_I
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


def _table_i(an: dict[str, RunAnalysis]) -> list[str]:
    """Table I (E2) with the paper's numbers, the floor ratio, per joint."""
    lines: list[str] = []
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
    return lines


def _table_e1(an: dict[str, RunAnalysis]) -> list[str]:
    """E1 (Fig. 9-10): baseline against MPC."""
    lines: list[str] = []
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
    return lines


def _table_methods(an: dict[str, RunAnalysis]) -> list[str]:
    """Every method's torque rate against its violation."""
    lines: list[str] = []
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
    return lines


def _notes(an: dict[str, RunAnalysis]) -> list[str]:
    """The targets, lockstep misses, mixed code versions, failed runs."""
    lines: list[str] = []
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
             "torque / dt (dt = 1 ms).", ""]
    for part in (_table_i, _table_e1, _table_methods, _notes):
        lines += part(an)
    return "\n".join(lines)
