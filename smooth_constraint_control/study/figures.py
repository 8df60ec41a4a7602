"""Figures of the main job (matplotlib, Agg, PNG), drawn from the recorded series (:mod:`.report`).

- ``fig09_10_e1_force.png`` (paper Fig. 9 and 10): E1 baseline (left) and MPC (right): (a) the
  force constraint f_max and the smoothed f̄, (b) the measured normal contact force, (c) the joint
  torques, (d) their rates τ̇;
- ``fig11_e2_path.png`` (Fig. 11): the tool path of each E2 row in the plane of the sinusoid and
  the obstacle's jump, with the real obstacle at its positions;
- ``fig12_e2_rows.png`` (Fig. 12): per E2 row (i)-(iv) and the floor: (a) the tool position along
  the sinusoid axis with the reference and the near surfaces of the real and smoothed obstacles,
  (b) the torques, (c) their rates;
- ``fig_methods.png``: every method's max |τ̇| against its violation (E1: contact force above
  the original f_max; E2: min distance to the real obstacle).

The jump times (read from the recorded raw bounds) are marked by dotted vertical lines; the
grey band t < 1 s lies outside the metrics window.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402 - after the backend choice
from matplotlib.patches import Circle  # noqa: E402

from .analysis import T_START, TAU_DOT_YARDSTICK, RunAnalysis, normal_force, scenario_and_params  # noqa: E402
from .targets import FORCE_TOLERANCE  # noqa: E402

JOINT_COLOURS = [f"C{i}" for i in range(7)]
E2_ROWS = ("e2_i", "e2_ii", "e2_iii", "e2_iv", "e2_floor")
E2_TITLES = {"e2_i": "(i) raw bound", "e2_ii": "(ii) eq. 19, α/β = 1e5",
             "e2_iii": "(iii) eq. 20-21, α/β = 1e5", "e2_iv": "(iv) eq. 20-21, α/β = 1e3",
             "e2_floor": "floor: obstacle never moves"}


def jump_times(t: np.ndarray, values: np.ndarray) -> list[float]:
    """Times at which a recorded raw bound changes (first sample with the new value)."""
    v = np.asarray(values, float).reshape(len(t), -1)
    ok = np.all(np.isfinite(v), axis=1)
    change = np.any(np.abs(np.diff(v, axis=0)) > 1e-12, axis=1) & ok[1:] & ok[:-1]
    return [float(x) for x in t[1:][change]]


def _mark(ax, jumps: Sequence[float], t0: float) -> None:
    for tj in jumps:
        ax.axvline(tj, color="k", ls=":", lw=1.0, zorder=0)
    ax.axvspan(t0, T_START, color="0.9", zorder=-1, lw=0)
    ax.grid(True, lw=0.3, alpha=0.5)


def _rate(s):
    return s.t[1:], np.diff(s.tau, axis=0) / s.dt


def _torques(ax_tau, ax_rate, a: RunAnalysis, jumps, legend: bool) -> None:
    s = a.series
    for j in range(s.tau.shape[1]):
        ax_tau.plot(s.t, s.tau[:, j], color=JOINT_COLOURS[j % 7], lw=0.9, label=f"joint {j + 1}")
    tr, rate = _rate(s)
    for j in range(rate.shape[1]):
        ax_rate.plot(tr, rate[:, j], color=JOINT_COLOURS[j % 7], lw=0.7)
    ax_tau.set_ylabel(r"$\tau$ [N m]")
    ax_rate.set_ylabel(r"$\dot\tau$ [N m/s]")
    m = a.metrics["max_abs_tau_dot"]
    w = tr >= T_START - 1e-9
    if np.any(w):  # the start-up transient (outside the window) must not set the scale
        lim = 1.15 * max(float(np.abs(rate[w]).max()), 1e-3)
        ax_rate.set_ylim(-lim, lim)
    ax_rate.text(0.99, 0.95, rf"max $|\dot\tau|$ = {m:.0f} N m/s (t $\geq$ {T_START:g} s)",
                 transform=ax_rate.transAxes, ha="right", va="top", fontsize=8,
                 bbox=dict(fc="white", ec="0.7", alpha=0.9))
    for ax in (ax_tau, ax_rate):
        _mark(ax, jumps, s.t[0])
    if legend:
        ax_tau.legend(fontsize=7, ncol=4, loc="lower left", framealpha=0.9)


def fig_e1(an: dict[str, RunAnalysis], path: Path) -> Path | None:
    keys = [k for k in ("e1_baseline", "e1_mpc") if k in an and an[k].series is not None]
    if not keys:
        return None
    fig, axes = plt.subplots(4, len(keys), figsize=(6.5 * len(keys), 11), sharex="col",
                             squeeze=False)
    titles = {"e1_baseline": "Fig. 9: baseline (raw bound + min-jerk term)",
              "e1_mpc": "Fig. 10: MPC smoothing of the force limit (eq. 14)"}
    for c, k in enumerate(keys):
        a = an[k]
        s = a.series
        params = _params(a)
        jumps = jump_times(s.t, s.f_max)
        ax = axes[0, c]
        ax.step(s.t, s.f_max[:, 0], where="post", color="k", ls="--", lw=1.2, label=r"$f_{max}$ (raw)")
        ax.plot(s.t, s.f_bar[:, 0], color="C0", lw=1.5, label=r"$\bar f$ (smoothed, published)")
        ax.set_ylabel("force limit [N]")
        ax.set_title(titles.get(k, k), fontsize=10)
        ax.legend(fontsize=8, loc="upper right")
        _mark(ax, jumps, s.t[0])
        ax = axes[1, c]
        fn = normal_force(s, params)
        fref = params["whole_body_controller"]["force_reference"]
        ax.step(s.t, s.f_max[:, 0], where="post", color="k", ls="--", lw=1.0, label=r"$f_{max}$ (raw)")
        ax.plot(s.t, fn, color="C3", lw=1.2, label="measured normal force")
        ax.axhline(fref, color="C2", lw=0.8, ls="-.", label=rf"$F_{{ref}}$ = {fref:g} N")
        ex = a.metrics.get("max_force_above_fmax")
        ax.text(0.01, 0.05, rf"max above $f_{{max}}$: {ex:+.3f} N" if ex is not None else "",
                transform=ax.transAxes, fontsize=8, bbox=dict(fc="white", ec="0.7", alpha=0.9))
        ax.set_ylabel("contact force [N]")
        ax.set_ylim(-2, max(25.0, float(np.nanmax(fn[s.t >= 0.2])) + 3) if len(fn) else 25)
        ax.legend(fontsize=8, loc="upper right")
        _mark(ax, jumps, s.t[0])
        _torques(axes[2, c], axes[3, c], a, jumps, legend=c == 0)
        axes[3, c].set_xlabel("t [s]")
    fig.suptitle("E1: pushing on a fixed box under a discontinuous contact force limit "
                 r"(dotted: jumps of $f_{max}$; grey: outside the metrics window)", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _params(a: RunAnalysis) -> dict:
    return scenario_and_params(a.record)[1]


def _axis(a: RunAnalysis) -> np.ndarray:
    axis = np.asarray(_params(a)["whole_body_controller"]["sinusoid_axis"], float)
    return axis / np.linalg.norm(axis)


def fig_e2_path(an: dict[str, RunAnalysis], path: Path) -> Path | None:
    keys = [k for k in E2_ROWS if k in an and an[k].series is not None]
    if not keys:
        return None
    fig, ax = plt.subplots(figsize=(8, 5.5))
    for i, k in enumerate(keys):
        a = an[k]
        ax.plot(a.tool[:, 1], a.tool[:, 2], color=f"C{i}", lw=1.2, label=E2_TITLES.get(k, k))
    a = an[keys[0]]
    ax.plot(a.reference[:, 1], a.reference[:, 2], color="k", ls="--", lw=0.9,
            label="reference sinusoid")
    # the real obstacle at each of its positions (section through its centre), with its times
    s = a.series
    jumps = jump_times(s.t, s.obstacles.reshape(len(s.t), -1))
    r = _scenario_radius(a)
    edges = [s.t[0], *jumps, s.t[-1]]
    spans: dict[tuple, list[str]] = {}
    for t0, t1 in zip(edges[:-1], edges[1:]):
        k0 = int(np.searchsorted(s.t, t0))
        c = tuple(np.round(s.obstacles[k0, 0, :], 9))
        spans.setdefault(c, []).append(f"{t0:.1f}-{t1:.1f} s")
    for c, when in spans.items():
        ax.add_patch(Circle((c[1], c[2]), r, fc="C3", ec="C3", alpha=0.25))
        ax.annotate("real obstacle\n" + ", ".join(when), (c[1], c[2] - r - 0.012), fontsize=8,
                    ha="center", va="top")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("y [m] (sinusoid axis; tool tip path projected on the y–z plane)")
    ax.set_ylabel("z [m]")
    ax.set_title("Fig. 11: E2 tool path (y–z plane) and the obstacle's positions "
                 f"(jumps at {', '.join(f'{x:g}' for x in jumps)} s)", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(True, lw=0.3, alpha=0.5)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _scenario_radius(a: RunAnalysis) -> float:
    return float(scenario_and_params(a.record)[0].obstacle_radii[0])


def fig_e2_rows(an: dict[str, RunAnalysis], path: Path) -> Path | None:
    keys = [k for k in E2_ROWS if k in an and an[k].series is not None]
    if not keys:
        return None
    fig, axes = plt.subplots(len(keys), 4, figsize=(21, 3.0 * len(keys) + 0.8), sharex=True,
                             squeeze=False)
    for i, k in enumerate(keys):
        a = an[k]
        s = a.series
        e = _axis(a)
        side = -np.sign(np.dot(np.nanmean(s.obstacles[:, 0, :] - a.tool, axis=0), e)) or -1.0
        jumps = jump_times(s.t, s.obstacles.reshape(len(s.t), -1))
        ax = axes[i, 0]
        r = _scenario_radius(a)
        ax.plot(s.t, a.tool @ e, color="C0", lw=1.3, label="tool")
        ax.plot(s.t, a.reference @ e, color="k", ls="--", lw=0.8, label="reference")
        ax.plot(s.t, s.obstacles_smoothed[:, 0, :] @ e + side * s.radii_smoothed[:, 0], color="C1",
                lw=1.6, label="smoothed obstacle, near surface")
        ax.step(s.t, s.obstacles[:, 0, :] @ e + side * r, where="post", color="C3", lw=1.0,
                ls="--", label="real obstacle, near surface")
        ax.set_ylabel("y [m]")
        d = a.metrics.get("min_obstacle_distance")
        ax.set_title(f"{E2_TITLES.get(k, k)}: position along the sinusoid axis"
                     + (f" (min distance {d * 1000:+.1f} mm)" if d is not None else ""), fontsize=9,
                     loc="left")
        near = s.obstacles[:, 0, :] @ e + side * r
        lo = min(np.nanmin(a.tool @ e), np.nanmin(a.reference @ e), np.nanmin(near)) - 0.05
        hi = max(np.nanmax(a.tool @ e), np.nanmax(a.reference @ e), np.nanmax(near)) + 0.05
        ax.set_ylim(lo, hi)
        _mark(ax, jumps, s.t[0])
        if i == 0:
            ax.legend(fontsize=7, loc="lower left", framealpha=0.9)
        ax = axes[i, 1]
        if a.distance is not None:
            ax.plot(s.t, 1000 * a.distance, color="C4", lw=1.2)
            low = float(np.nanmin(a.distance)) * 1000
            top = 100.0 if low < 80.0 else low + 50.0    # the approach, not the far side
            ax.set_ylim(min(-5.0, 1.3 * low), top)
        ax.axhline(0.0, color="C3", lw=0.8, ls=":")
        ax.set_ylabel("distance [mm] (clipped)")
        ax.set_title("min distance robot – real obstacle (< 0: penetration)", fontsize=9)
        _mark(ax, jumps, s.t[0])
        _torques(axes[i, 2], axes[i, 3], a, jumps, legend=i == 0)
        axes[i, 2].set_title("joint torques", fontsize=9)
        axes[i, 3].set_title("torque rates", fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle("Fig. 12: E2 per row (dotted: obstacle jumps; grey: outside the metrics window)",
                 fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def fig_methods(an: dict[str, RunAnalysis], path: Path) -> Path | None:
    e1 = [a for k, a in an.items() if k.startswith("e1_") and a.metrics]
    e2 = [a for k, a in an.items() if k.startswith("e2_") and a.metrics and k != "e2_floor"]
    if not e1 and not e2:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(13, 5))

    def label(a):
        return a.row.method if a.row.role == "alternative" else \
            {"e1_baseline": "baseline (none)", "e1_mpc": "MPC (eq. 14)"}.get(a.key, E2_TITLES.get(a.key, a.key))

    panels = ((axes[0], e1, "max_force_above_fmax", 1.0, r"contact force above the original $f_{max}$ [N]",
               "E1: torque rate against force-limit violation"),
              (axes[1], e2, "min_obstacle_distance", 1000.0, "min distance to the real obstacle [mm]",
               "E2: torque rate against obstacle clearance"))
    offsets = [(8, 10), (8, -16), (8, 28), (8, -34), (8, 46)]   # labels of close points apart
    for ax, items, name, scale, ylabel, title in panels:
        pts = sorted(((a.metrics["max_abs_tau_dot"], a.metrics.get(name), a) for a in items
                      if a.metrics.get(name) is not None), key=lambda p: p[0])
        for i, (x, y, a) in enumerate(pts):
            alt = a.row.role == "alternative"
            ax.scatter([x], [y * scale], marker="s" if alt else "o", s=40,
                       color="C1" if alt else "C0", zorder=3)
            ax.annotate(label(a), (x, y * scale), textcoords="offset points",
                        xytext=offsets[i % len(offsets)], fontsize=8,
                        arrowprops=dict(arrowstyle="-", lw=0.5, color="0.5"))
        ax.set_xscale("log")
        ax.axvline(TAU_DOT_YARDSTICK, color="k", ls="--", lw=0.8)
        ax.text(TAU_DOT_YARDSTICK, 0.02, f" {TAU_DOT_YARDSTICK:g} N m/s per joint", rotation=90,
                transform=ax.get_xaxis_transform(), fontsize=7, va="bottom")
        ax.set_xlabel(r"max $|\dot\tau|$ [N m/s] (log)")
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", lw=0.3, alpha=0.5)
    axes[0].axhline(FORCE_TOLERANCE, color="C3", lw=0.8, ls=":")
    axes[0].text(0.01, FORCE_TOLERANCE, f" tolerance {FORCE_TOLERANCE:g} N",
                 transform=axes[0].get_yaxis_transform(), fontsize=7, va="bottom", color="C3")
    axes[1].axhline(0.0, color="C3", lw=0.8, ls=":")
    axes[1].text(0.01, 0.0, " contact with the real obstacle", transform=axes[1].get_yaxis_transform(),
                 fontsize=7, va="bottom", color="C3")
    fig.suptitle("All methods: circles = paper's rows, squares = alternatives", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def make_figures(results: str | Path, an: dict[str, RunAnalysis]) -> list[Path]:
    """Every figure that the finished runs allow; their paths."""
    root = Path(results)
    out = [fig_e1(an, root / "fig09_10_e1_force.png"),
           fig_e2_path(an, root / "fig11_e2_path.png"),
           fig_e2_rows(an, root / "fig12_e2_rows.png"),
           fig_methods(an, root / "fig_methods.png")]
    return [p for p in out if p is not None]
