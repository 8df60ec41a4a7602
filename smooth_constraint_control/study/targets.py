"""The targets of the main job, each checked on the measured metrics (README "Targets")."""

from __future__ import annotations

from dataclasses import dataclass

from .analysis import TAU_DOT_YARDSTICK, RunAnalysis

FORCE_TOLERANCE = 0.5         # [N] E1: allowed contact force above the original f_max


E1_RATIO = 20.0               # E1: baseline max τ̇ / MPC max τ̇ at least


E2_RATIO = 95.0               # E2: (i) / (iv) at least (the paper's 32358 / 339)


FLOOR_FACTOR = 1.5            # E2: (iv) at most this times the floor row


TIE_TOL = 1e-3                # E2 ordering: rows within this relative difference are a tie, not ">"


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


def targets(an: dict[str, RunAnalysis]) -> list[Target]:
    """The main job's targets (README "Targets") from the measured metrics."""
    rate = {k: metric(an, k, "max_abs_tau_dot") for k in ("e2_i", "e2_ii", "e2_iii", "e2_iv", "e2_floor")}
    out = []
    seq = [rate[k] for k in ("e2_i", "e2_ii", "e2_iii", "e2_iv")]
    if all(v is not None for v in seq):
        strict = [a > b * (1 + TIE_TOL) for a, b in zip(seq, seq[1:])]
        text = f"{seq[0]:.0f}" + "".join(f" {'>' if ok else ('=' if abs(a - b) <= TIE_TOL * b else '<')} {b:.0f}"
                                         for ok, a, b in zip(strict, seq, seq[1:]))
        out.append(Target("E2: max |τ̇| ordering (i) > (ii) > (iii) > (iv)", text, all(strict)))
    else:
        out.append(Target("E2: max |τ̇| ordering (i) > (ii) > (iii) > (iv)", "rows missing", None))
    i, iv, floor = rate["e2_i"], rate["e2_iv"], rate["e2_floor"]
    out.append(Target(f"E2: (i) / (iv) ≥ {E2_RATIO:g}",
                      f"{i / iv:.1f}" if i and iv else "rows missing",
                      (i / iv >= E2_RATIO) if i and iv else None))
    out.append(Target(f"E2: (iv) ≤ {FLOOR_FACTOR:g} × floor",
                      f"{iv:.0f} vs {FLOOR_FACTOR * floor:.1f} ({iv / floor:.0f} × floor)"
                      if iv and floor else "rows missing",
                      (iv <= FLOOR_FACTOR * floor) if iv and floor else None))
    out.append(Target(f"E2: (iv) ≤ {TAU_DOT_YARDSTICK:g} N m/s",
                      f"{iv:.0f} N m/s" if iv else "row missing",
                      (iv <= TAU_DOT_YARDSTICK) if iv else None))
    keys = [k for k in ("e2_i", "e2_ii", "e2_iii", "e2_iv", "e2_floor") if metric(an, k, "min_obstacle_distance") is not None]
    if keys:
        d = {k: metric(an, k, "min_obstacle_distance") for k in keys}
        out.append(Target("E2: min distance to the real obstacle ≥ 0 in every row",
                          ", ".join(f"{short_name(k)} {v * 1000:+.1f} mm" for k, v in d.items()),
                          all(v >= 0 for v in d.values()) and len(keys) == 5))
    else:
        out.append(Target("E2: min distance to the real obstacle ≥ 0 in every row", "rows missing", None))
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
    return {"e2_i": "(i)", "e2_ii": "(ii)", "e2_iii": "(iii)", "e2_iv": "(iv)", "e2_floor": "floor",
            "e1_baseline": "baseline", "e1_mpc": "MPC"}.get(key, key.split("_", 1)[-1])
