"""The study's statistics over its scenes (``montecarlo``): per method the distribution of each
metric, and the counts of scenes where a claim of Table I fails; its README table.

Per method and metric: median, p5, p95 and the worst (max of max |τ̇| and of the tracking error,
min of (i)/row and of the distance margin), over the scenes where the run finished. Counts (a
scene counts once): a smoothed row below the safety distance (min distance to the real obstacle
< d_safe − :data:`DISTANCE_TOLERANCE`), into the obstacle (< 0), a smoothed bound less conservative
than the raw one at any step, a QP failure (hard failures, slack or safe commands), the strict
ordering (i) > (ii) > (iii) > (iv) failed, (i)/(iv) < ``targets.E2_RATIO``; the last two also
over the scenes whose jump loads the arm (row (i)'s max |τ̇| above the 1000 N m/s yardstick):
where the raw row barely reacts (a tool already moving away from where the sphere lands), the
smoothing has no jump to take out and only adds the approach of the smoothed sphere.
"""

from __future__ import annotations

import numpy as np

from .analysis import TAU_DOT_YARDSTICK
from .targets import E2_RATIO

#: (label, smoother method, α/β) of each run of a scene: Table I's rows, then the alternatives.
METHODS = (("i", "none", None), ("ii", "mpc", 1e5), ("iii", "mpc_dynamic", 1e5),
           ("iv", "mpc_dynamic", 1e3), ("linear_ramp", "linear_ramp", None),
           ("quintic", "quintic", None), ("ruckig", "ruckig", None), ("lowpass", "lowpass", None))
LABELS = tuple(m[0] for m in METHODS)
ORDERED = ("i", "ii", "iii", "iv")
#: the pairs of the ordering, "a_not_above_b": row a's max |τ̇| not above row b's (loaded scenes)
PAIRS = tuple(f"{a}_not_above_{b}" for a, b in zip(ORDERED, ORDERED[1:]))
SCENE_COUNTS = ("ordering_failed", "ratio_below_target", "loaded", "loaded_ordering_failed",
                "loaded_ratio_below_target", *PAIRS)
DISTANCE_TOLERANCE = 5e-4     # [m] below d_safe before a row counts as below it
#: metric -> (what, unit scale, the worst is the max (True) or the min)
METRICS = {"max_abs_tau_dot": ("max |τ̇| [N m/s]", 1.0, True),
           "ratio_to_raw": ("(i) / row, where the jump loads the arm", 1.0, False),
           "safety_margin": ("min distance − d_safe [mm]", 1e3, False),
           "rms_tracking_error": ("rms tracking error [mm]", 1e3, True)}


def _short(v):
    """A number to 6 significant digits (ints, None and text as they are)."""
    return float(f"{v:.6g}") if isinstance(v, float) else v


def to_columns(results: list[dict]) -> dict:
    """The scenes' results (one dict per scene, as a task returns it) as columns: a list per
    scene field, per landing coordinate and per (row, metric), numbers to 6 significant digits
    (study.json; :func:`from_columns` is the inverse)."""
    fields = list(results[0]["scene"]) if results else []
    labels = sorted({k for r in results for k in r.get("runs", {})}, key=list(LABELS).index)
    names = sorted({m for r in results for run in r.get("runs", {}).values() for m in run})
    return {"scene": {f: [r["scene"][f] for r in results] for f in fields},
            "landing": [r.get("landing") for r in results],
            "error": [r.get("error") for r in results],
            "runs": {k: {m: [_short(r.get("runs", {}).get(k, {}).get(m)) for r in results]
                         for m in names} for k in labels}}


def from_columns(cols: dict) -> list[dict]:
    """The per-scene results of :func:`to_columns`' columns (runs without their None metrics)."""
    n = len(cols["landing"])
    out = []
    for i in range(n):
        r = {"scene": {f: v[i] for f, v in cols["scene"].items()}, "landing": cols["landing"][i],
             "runs": {k: {m: v[i] for m, v in run.items() if v[i] is not None}
                      for k, run in cols["runs"].items()}}
        r["runs"] = {k: v for k, v in r["runs"].items() if v}
        if cols["error"][i] is not None:
            r["error"] = cols["error"][i]
        out.append(r)
    return out


def run_values(scene_result: dict) -> dict[str, dict[str, float]]:
    """{label: {metric: value}} of one scene's finished runs (ratio and margin derived here; the
    ratio only where the jump loads the arm, row (i) above the yardstick, else None)."""
    runs = scene_result["runs"]
    d_safe = scene_result["scene"]["safety_distance"]
    raw = runs.get("i", {}).get("max_abs_tau_dot")
    out = {}
    for label, r in runs.items():
        if "error" in r:
            continue
        out[label] = {"max_abs_tau_dot": r["max_abs_tau_dot"],
                      "ratio_to_raw": raw / r["max_abs_tau_dot"]
                      if raw and raw > TAU_DOT_YARDSTICK else None,
                      "safety_margin": r["min_obstacle_distance"] - d_safe,
                      "rms_tracking_error": r["rms_tracking_error"]}
    return out


def _distribution(values: list[float], worst_is_max: bool) -> dict:
    v = np.asarray(values, float)
    if not v.size:
        return {"n": 0}
    p5, p50, p95 = np.percentile(v, [5, 50, 95])
    return {"n": int(v.size), "median": float(p50), "p5": float(p5), "p95": float(p95),
            "worst": float(v.max() if worst_is_max else v.min())}


def _scene_flags(result: dict) -> dict[str, dict[str, bool]]:
    """{label: {count: bool}} of one scene, and "scene": the ordering flags."""
    d_safe = result["scene"]["safety_distance"]
    flags = {}
    for label, r in result["runs"].items():
        if "error" in r:
            flags[label] = {"run_failed": True}
            continue
        d = r["min_obstacle_distance"]
        flags[label] = {
            "run_failed": False,
            "below_safety_distance": label != "i" and d < d_safe - DISTANCE_TOLERANCE,
            "into_obstacle": d < 0.0,
            "less_conservative": r["less_conservative_steps"] > 0,
            "qp_failure": bool(r["qp_failures"] or r["slack_uses"] or r["safe_commands"])}
    rate = [result["runs"].get(k, {}).get("max_abs_tau_dot") for k in ORDERED]
    known = None not in rate
    loaded = known and rate[0] > TAU_DOT_YARDSTICK
    ordering = known and not all(a > b for a, b in zip(rate, rate[1:]))
    ratio = known and rate[0] / rate[3] < E2_RATIO
    flags["scene"] = {"ordering_failed": ordering, "ratio_below_target": ratio, "loaded": loaded,
                      "loaded_ordering_failed": loaded and ordering,
                      "loaded_ratio_below_target": loaded and ratio}
    for pair, a, b in zip(PAIRS, rate, rate[1:]):
        flags["scene"][pair] = loaded and not a > b
    return flags


def summarize(results: list[dict]) -> dict:
    """Distributions per method and metric, and the counts, over ``results`` (one per scene)."""
    values = [run_values(r) for r in results]
    dist = {label: {m: _distribution([v[label][m] for v in values
                                      if label in v and v[label][m] is not None], spec[2])
                    for m, spec in METRICS.items()} for label in LABELS}
    flags = [_scene_flags(r) for r in results]
    counts = {label: {k: sum(1 for f in flags if f.get(label, {}).get(k))
                      for k in ("run_failed", "below_safety_distance", "into_obstacle",
                                "less_conservative", "qp_failure")} for label in LABELS}
    counts["scene"] = {k: sum(1 for f in flags if f["scene"][k]) for k in SCENE_COUNTS}
    robots = sorted({r["scene"]["robot"] for r in results})
    return {"scenes": len(results),
            "scenes_per_robot": {b: sum(r["scene"]["robot"] == b for r in results)
                                 for b in robots},
            "distributions": dist, "counts": counts}


def _cell(d: dict, scale: float, fmt: str) -> str:
    if not d.get("n"):
        return "–"
    return (f"{fmt.format(d['median'] * scale)} ({fmt.format(d['p5'] * scale)}–"
            f"{fmt.format(d['p95'] * scale)}; {fmt.format(d['worst'] * scale)})")


def markdown(summary: dict) -> str:
    """The README table: per method the medians (p5–p95; worst) and the counts of scenes."""
    n = summary["scenes"]
    c = summary["counts"]
    lines = ["| row | max \\|τ̇\\| [N m/s] | (i) / row, loaded scenes | min distance − d_safe [mm] | "
             "below d_safe | less conservative | QP failure |",
             "|---|---|---|---|---|---|---|"]
    for label in LABELS:
        d = summary["distributions"][label]
        name = f"({label})" if label in ORDERED else label
        below = "–" if label == "i" else str(c[label]["below_safety_distance"])
        lines.append(f"| {name} | {_cell(d['max_abs_tau_dot'], 1, '{:.0f}')} | "
                     f"{'–' if label == 'i' else _cell(d['ratio_to_raw'], 1, '{:.3g}')} | "
                     f"{_cell(d['safety_margin'], 1e3, '{:+.1f}')} | {below} | "
                     f"{c[label]['less_conservative']} | {c[label]['qp_failure']} |")
    robots = ", ".join(f"{k} {v}" for k, v in summary["scenes_per_robot"].items())
    sc = c["scene"]
    lines += ["", f"{n} scenes ({robots}); per cell: median (p5–p95; worst). The strict ordering "
              f"(i) > (ii) > (iii) > (iv) failed in {sc['ordering_failed']} scenes and (i) / (iv) "
              f"< {E2_RATIO:g} in {sc['ratio_below_target']}; of the {sc['loaded']} scenes whose "
              f"jump loads the arm (row (i) above {TAU_DOT_YARDSTICK:g} N m/s) in "
              f"{sc['loaded_ordering_failed']} and {sc['loaded_ratio_below_target']} (there "
              + ", ".join(f"({a}) ≤ ({b}) in {sc[p]}"
                          for p, a, b in zip(PAIRS, ORDERED, ORDERED[1:])) + "). Row (i) went "
              f"into the obstacle in {c['i']['into_obstacle']} scenes; below d_safe: more than "
              f"{DISTANCE_TOLERANCE * 1e3:g} mm below it."]
    return "\n".join(lines)
