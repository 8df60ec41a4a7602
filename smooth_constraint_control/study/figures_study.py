"""The study's figure (``montecarlo``): per method, the distribution over the scenes of max |τ̇|,
(i)/row, the distance margin to the safety distance and the tracking error (box: p25–p75 with
the median, whiskers p5–p95, a cross at the worst scene)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .plotting import ROW_STYLE, plt, save, style
from .study_stats import LABELS, METRICS, ORDERED, from_columns, run_values
from .targets import E2_RATIO

#: panel -> (log scale, reference line, its label)
PANELS = {"max_abs_tau_dot": (True, None, ""),
          "ratio_to_raw": (True, E2_RATIO, f"(i)/(iv) target {E2_RATIO:g}"),
          "safety_margin": (False, 0.0, "d_safe"),
          "rms_tracking_error": (False, None, "")}


def _name(label: str) -> str:
    return f"({label})" if label in ORDERED else label


def fig_study(doc: dict, path: Path) -> Path:
    style()
    values = [run_values(r) for r in from_columns(doc["results"]) if "error" not in r]
    fig, axes = plt.subplots(2, 2, figsize=(11.5, 7.2))
    for ax, (metric, (what, scale, worst_is_max)) in zip(axes.flat, METRICS.items()):
        log, ref, ref_label = PANELS[metric]
        labels = [m for m in LABELS if not (metric == "ratio_to_raw" and m == "i")]
        data = [np.array([v[m][metric] for v in values if m in v and v[m][metric] is not None])
                * scale for m in labels]
        keep = [k for k, d in enumerate(data) if d.size]
        data, labels = [data[k] for k in keep], [labels[k] for k in keep]
        box = ax.boxplot(data, whis=(5, 95), showfliers=False, patch_artist=True,
                         medianprops=dict(color="k"))
        for patch, m in zip(box["boxes"], labels):
            patch.set_facecolor(ROW_STYLE.get(m, {}).get("color", "0.75"))
            patch.set_alpha(0.55)
        worst = [d.max() if worst_is_max else d.min() for d in data]
        ax.plot(range(1, len(data) + 1), worst, "kx", ms=7, label="worst scene")
        if ref is not None:
            ax.axhline(ref, color="C3", ls="--", lw=1.0, label=ref_label)
        ax.set_xticks(range(1, len(labels) + 1), [_name(m) for m in labels], rotation=20)
        if log:
            ax.set_yscale("log")
        ax.set_title(what)
        ax.grid(True, axis="y", lw=0.3, alpha=0.5)
        ax.legend(loc="best", fontsize=9)
    counts = doc["summary"]["scenes_per_robot"]
    fig.suptitle(f"Table I over {doc['summary']['scenes']} random scenes ("
                 + ", ".join(f"{k} {v}" for k, v in counts.items())
                 + "): box p25–p75, whiskers p5–p95, × the worst scene")
    fig.tight_layout()
    return save(fig, path)
