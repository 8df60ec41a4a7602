"""What every figure of the main job shares (matplotlib, Agg, PNG): the style, sized for the
README (figures 11.5 in wide at 100 dpi, so 10-11 pt text reads at about 9 pt in GitHub's
~980 px column), the marks of the jump instants and of the metrics window, the row styles of Table I."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Sequence

import numpy as np

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402 - after the backend choice

from .analysis import T_START  # noqa: E402

DPI = 100
FONT = {"font.size": 11, "axes.titlesize": 11, "axes.labelsize": 11, "legend.fontsize": 10.5,
        "xtick.labelsize": 10, "ytick.labelsize": 10, "figure.titlesize": 12.5}
#: joint colours: the tab10 cycle without orange and red, which mark the spheres
JOINT_COLOURS = ["C0", "C2", "C4", "C5", "C6", "C8", "C9"]

#: Table I's rows told apart by colour, line style and marker (rows (ii) and (iii) included).
ROW_STYLE = {"i": dict(color="C3", ls="-", marker="o"), "ii": dict(color="C0", ls="--", marker="^"),
             "iii": dict(color="C2", ls="-.", marker="v"), "iv": dict(color="C4", ls=":", marker="D"),
             "floor": dict(color="0.45", ls="-", marker="s")}
ROW_TITLE = {"i": "(i) raw bound", "ii": "(ii) eq. 19, α/β = 1e5", "iii": "(iii) eq. 20-21, α/β = 1e5",
             "iv": "(iv) eq. 20-21, α/β = 1e3", "floor": "floor: obstacle never moves"}
PANEL = {"i": "(a)", "ii": "(b)", "iii": "(c)", "iv": "(d)", "floor": "(e)"}


def row_tail(key: str) -> str:
    """'i' ... 'iv', 'floor' of a Table I row key (any E2 table), else the key's tail."""
    return key.split("_", 1)[-1]


def style() -> None:
    plt.rcParams.update(FONT)


def jump_times(t: np.ndarray, values: np.ndarray) -> list[float]:
    """Times at which a recorded raw bound changes (first sample with the new value)."""
    v = np.asarray(values, float).reshape(len(t), -1)
    ok = np.all(np.isfinite(v), axis=1)
    change = np.any(np.abs(np.diff(v, axis=0)) > 1e-12, axis=1) & ok[1:] & ok[:-1]
    return [float(x) for x in t[1:][change]]


def mark(ax, jumps: Sequence[float], t0: float, window: bool = True) -> None:
    """Dotted lines at the jumps; grey band before the metrics window; a light grid."""
    for tj in jumps:
        ax.axvline(tj, color="k", ls=":", lw=1.0, zorder=0)
    if window:
        ax.axvspan(t0, T_START, color="0.9", zorder=-1, lw=0)
    ax.grid(True, lw=0.3, alpha=0.5)


def rate(series) -> tuple[np.ndarray, np.ndarray]:
    """(t_k, τ̇_k = (τ_k − τ_{k−1}) / dt) for k ≥ 1."""
    return series.t[1:], np.diff(series.tau, axis=0) / series.dt


#: Largest change of a pixel's channel (of 1) for a redrawing to be the figure on disk: a line
#: moved by a small fraction of a pixel (numbers that agree to rounding, report.AGREEMENT_ABS)
#: changes the antialiasing of the pixels along it by 1-2 levels of 255; a line moved by 0.1
#: pixel, a label or a colour changes some by far more (measured on a 400 × 300 px plot: a
#: vertex moved by 2e-4 px changed 76 pixels by 1 level, by 2e-2 px 419 pixels by up to 7).
SAME_PICTURE = 2.5 / 255


def save(fig, path: Path) -> Path:
    """Write ``fig`` to ``path`` (PNG), unless the file there is already this picture (no pixel
    further from it than :data:`SAME_PICTURE`): a rerun on another machine leaves it untouched."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    new = buf.getvalue()
    path = Path(path)
    if not (path.is_file() and _same_picture(path.read_bytes(), new)):
        path.write_bytes(new)
    return path


def _same_picture(old: bytes, new: bytes) -> bool:
    if old == new:
        return True
    try:
        a, b = plt.imread(io.BytesIO(old), format="png"), plt.imread(io.BytesIO(new), format="png")
    except (OSError, ValueError, SyntaxError):
        return False
    return a.shape == b.shape and float(np.abs(a - b).max(initial=0.0)) <= SAME_PICTURE
