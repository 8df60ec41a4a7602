"""The targets of the main job, each checked on the measured metrics (README "Targets")."""

from __future__ import annotations

from dataclasses import dataclass

from .analysis import TAU_DOT_YARDSTICK, RunAnalysis
from .rows import E2_TABLES, ROMAN, TABLE_I

FORCE_TOLERANCE = 0.5         # [N] E1: allowed contact force above the original f_max


E1_RATIO = 20.0               # E1: baseline max τ̇ / MPC max τ̇ at least


E2_RATIO = 95.0               # E2: (i) / (iv) at least (the paper's 32358 / 339)


E2_STEP = 0.05                # E2 ordering: each row at least 5 % below the one before


@dataclass
class Target:
    name: str
    measured: str
    ok: bool | None           # None: a row it needs is missing

    def to_dict(self) -> dict:
        return {"name": self.name, "measured": self.measured, "ok": self.ok}


def metric(an: dict[str, RunAnalysis], key: str, name: str):
    a = an.get(key)
    return None if a is None or not a.metrics else a.metrics.get(name)


def _ordering(rate: list) -> Target:
    name = (f"E2: max |τ̇| (i) > (ii) > (iii) > (iv), each ≥ {100 * E2_STEP:g} % below the one "
            "before")
    if any(v is None for v in rate):
        return Target(name, "rows missing", None)
    steps = [1.0 - b / a for a, b in zip(rate, rate[1:])]
    text = f"{rate[0]:.0f}" + "".join(f" {'>' if d > 0 else ('=' if d == 0 else '<')} {b:.0f}"
                                      for d, b in zip(steps, rate[1:]))
    text += " (" + ", ".join(f"{-100 * d:+.1f} %" for d in steps) + ")"
    return Target(name, text, all(d >= E2_STEP for d in steps))


def _table_i_targets(an: dict[str, RunAnalysis]) -> list[Target]:
    keys = TABLE_I.keys
    rate = [metric(an, k, "max_abs_tau_dot") for k in keys[:4]]
    out = [_ordering(rate)]
    i, iv = rate[0], rate[3]
    out.append(Target(f"E2: (i) / (iv) ≥ {E2_RATIO:g}",
                      f"{i:.0f} / {iv:.0f} = {i / iv:.1f}" if i and iv else "rows missing",
                      (i / iv >= E2_RATIO) if i and iv else None))
    out.append(Target(f"E2: (iv) ≤ {TAU_DOT_YARDSTICK:g} N m/s",
                      f"{iv:.0f} N m/s" if iv else "row missing",
                      (iv <= TAU_DOT_YARDSTICK) if iv else None))
    d = {k: metric(an, k, "min_obstacle_distance") for k in keys}
    have = {k: v for k, v in d.items() if v is not None}
    out.append(Target("E2: min distance to the real obstacle ≥ 0 in every row",
                      ", ".join(f"{short_name(k)} {v * 1000:+.1f} mm" for k, v in have.items())
                      or "rows missing",
                      all(v >= 0 for v in have.values()) if len(have) == len(keys) else None))
    qp = {k: [metric(an, k, n) for n in ("qp_failures", "slack_uses", "safe_commands")]
          for k in keys}
    full = {k: v for k, v in qp.items() if None not in v}
    bad = {k: v for k, v in full.items() if any(v)}
    out.append(Target("E2: no QP failure, slack or safe command in any row",
                      ("none in " + ", ".join(short_name(k) for k in full)) if not bad else
                      "; ".join(f"{short_name(k)}: {v[0]} failures, {v[1]} slack, {v[2]} safe"
                                for k, v in bad.items()),
                      not bad if len(full) == len(keys) else None))
    return out


def targets(an: dict[str, RunAnalysis]) -> list[Target]:
    """The main job's targets (README "Targets") from the measured metrics: Table I's E2
    (``rows.TABLE_I``) and E1. The late approach has none: it shows a limit (README)."""
    out = _table_i_targets(an)
    ex = metric(an, "e1_mpc", "max_force_above_fmax")
    out.append(Target(f"E1: contact force above the original f_max ≤ {FORCE_TOLERANCE:g} N (MPC)",
                      f"{ex:+.3f} N" if ex is not None else "row missing",
                      (ex <= FORCE_TOLERANCE) if ex is not None else None))
    b, m = metric(an, "e1_baseline", "max_abs_tau_dot"), metric(an, "e1_mpc", "max_abs_tau_dot")
    out.append(Target(f"E1: max |τ̇| baseline / MPC ≥ {E1_RATIO:g}",
                      f"{b:.0f} / {m:.1f} = {b / m:.1f}" if b and m else "rows missing",
                      (b / m >= E1_RATIO) if b and m else None))
    return out


def short_name(key: str) -> str:
    """(i) ... (iv), floor, baseline, MPC, or the alternative's method."""
    tail = key.split("_", 1)[-1]
    if key.split("_", 1)[0] in {t.prefix for t in E2_TABLES} and tail in (*ROMAN, "floor"):
        return "floor" if tail == "floor" else f"({tail})"
    return {"e1_baseline": "baseline", "e1_mpc": "MPC"}.get(key, tail)
