"""``fig_sweep.png``: the α/β × N_T map of :mod:`.sweep` as heat maps, one row per method (eq. 19,
eq. 20-21), one column per quantity (max |τ̇|, min distance to the real obstacle, mean and max of
how far the smoothed sphere stays from the real one; a quantity equal at every point is given in
the title instead of a column); the paper's rows (ii)-(iv) boxed."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from matplotlib.colors import LogNorm
from matplotlib.patches import Rectangle

from .plotting import plt, save, style

COLUMNS = (("max_abs_tau_dot", 1.0, "max |τ̇| [N m/s]", "{:.0f}", True),
           ("min_obstacle_distance", 1000.0, "min distance to the real obstacle [mm]", "{:+.1f}", False),
           ("obstacle_gap_mean", 1000.0, "smoothed − real sphere, mean [mm]", "{:.1f}", False),
           ("obstacle_gap_max", 1000.0, "smoothed − real sphere, max [mm]", "{:.0f}", False))
METHOD_TITLE = {"mpc": "eq. 19 (mpc)", "mpc_dynamic": "eq. 20-21 (mpc_dynamic)"}


def grid(doc: dict, method: str, name: str) -> np.ndarray:
    """(len(horizons), len(ratios)) values of one metric (NaN where the point is missing)."""
    ratios, horizons = doc["ratios"], doc["horizons"]
    out = np.full((len(horizons), len(ratios)), np.nan)
    for p in doc["points"]:
        if p["method"] == method and p.get(name) is not None:
            out[horizons.index(p["horizon"]), ratios.index(p["ratio"])] = p[name]
    return out


def _heat(ax, values: np.ndarray, doc: dict, fmt: str, log: bool, vmin, vmax):
    norm = LogNorm(vmin, vmax) if log else None
    im = ax.imshow(values, origin="lower", aspect="auto", cmap="viridis", norm=norm,
                   vmin=None if log else vmin, vmax=None if log else vmax)
    mid = math.sqrt(vmin * vmax) if log else 0.5 * (vmin + vmax)
    for (i, j), v in np.ndenumerate(values):
        if np.isfinite(v):
            ax.text(j, i, fmt.format(v), ha="center", va="center", fontsize=8,
                    color="white" if v < mid else "black")
    ax.set_xticks(range(len(doc["ratios"])), [f"1e{round(math.log10(r))}" for r in doc["ratios"]])
    ax.set_yticks(range(len(doc["horizons"])), [f"{h:g}" for h in doc["horizons"]])
    return im


def _constant(doc: dict, name: str) -> float | None:
    """The value of a metric if it is the same (to 1e-9) at every smoothed point, else None."""
    vals = [p[name] for p in doc["points"] if p["method"] != "none" and p.get(name) is not None]
    return vals[0] if len(vals) > 1 and max(vals) - min(vals) <= 1e-9 else None


def fig_sweep(doc: dict, path: Path) -> Path:
    style()
    methods = doc["methods"]
    columns = [c for c in COLUMNS if _constant(doc, c[0]) is None]
    same = [f"{c[2].split(' [')[0]} = {c[3].format(_constant(doc, c[0]) * c[1])} "
            f"{c[2].split('[')[-1].rstrip(']')} at every point" for c in COLUMNS if c not in columns]
    fig, axes = plt.subplots(len(methods), len(columns), figsize=(4.1 * len(columns) + 0.6,
                             3.4 * len(methods) + 1.3), squeeze=False)
    raw = next((p for p in doc["points"] if p["method"] == "none"), None)
    for c, (name, scale, title, fmt, log) in enumerate(columns):
        data = [grid(doc, m, name) * scale for m in methods]
        finite = np.concatenate([d[np.isfinite(d)] for d in data]) if data else np.zeros(0)
        if not finite.size:
            continue
        lo, hi = float(finite.min()), float(finite.max())
        if log:
            lo, hi = max(lo, 1e-3), max(hi, lo * 1.01)
        elif hi <= lo:
            hi = lo + 1.0
        for r, m in enumerate(methods):
            ax = axes[r, c]
            im = _heat(ax, data[r], doc, fmt, log, lo, hi)
            for key, (pm, ratio, horizon) in doc["paper_points"].items():
                if pm == m:
                    ax.add_patch(Rectangle((doc["ratios"].index(ratio) - 0.5,
                                            doc["horizons"].index(horizon) - 0.5), 1, 1, fill=False,
                                           ec="red", lw=2.0))
                    ax.text(doc["ratios"].index(ratio) - 0.45, doc["horizons"].index(horizon) + 0.45,
                            f"({key})", ha="left", va="top", fontsize=8, color="red",
                            fontweight="bold")
            if r == 0:
                ax.set_title(title, loc="left")
            ax.set_xlabel("α/β (β = 1)")
            ax.set_ylabel(f"{METHOD_TITLE.get(m, m)}\nN_T [s]" if c == 0 else "N_T [s]")
            fig.colorbar(im, ax=ax, fraction=0.05, pad=0.02)
    ref = (f"raw bound (i): max |τ̇| = {raw['max_abs_tau_dot']:.0f} N m/s, min distance "
           f"{1000 * raw['min_obstacle_distance']:+.1f} mm" if raw else "")
    fig.suptitle(f"α/β × N_T on {doc['scenario']} (in process, t ≥ {doc['t_start']:g} s; red "
                 f"boxes: the paper's rows (ii)-(iv))\n" + "; ".join([ref, *same]))
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    return save(fig, path)
