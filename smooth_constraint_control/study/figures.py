"""Figures of the main job (matplotlib, Agg, PNG), drawn from the recorded series (:mod:`.report`).

- ``fig09_10_e1_force.png`` (paper Fig. 9 and 10): E1 baseline (left) and MPC (right): (a) the
  force constraint f_max and the smoothed f̄, (b) the measured normal contact force, (c) the joint
  torques, (d) |τ̇| per joint on one log axis for both columns;
- ``fig11_<prefix>_path.png`` and ``fig12_<prefix>_rows.png`` (Fig. 11, 12) for each E2 scenario:
  :mod:`.figures_e2`;
- ``fig_methods.png``: every method's max |τ̇| against its violation (E1: contact force above
  the original f_max; E2: min distance to the real obstacle), one marker per row.

Styles and the marks of the jumps and of the metrics window: :mod:`.plotting`. The sweep's
figure is :mod:`.figures_sweep`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from matplotlib.lines import Line2D

from .analysis import TAU_DOT_YARDSTICK, RunAnalysis, normal_force, scenario_and_params
from .figures_e2 import fig_e2_path, fig_e2_rows
from .plotting import JOINT_COLOURS, ROW_STYLE, jump_times, mark, plt, rate, row_tail, save, style
from .rows import E2_TABLES, TABLE_I
from .targets import FORCE_TOLERANCE

E1_TITLES = {"e1_baseline": "Fig. 9: baseline (raw bound + min-jerk term)",
             "e1_mpc": "Fig. 10: MPC smoothing of the force limit (eq. 14)"}


def _e1_column(axes, a: RunAnalysis, title: str) -> None:
    s = a.series
    params = scenario_and_params(a.record)[1]
    jumps = jump_times(s.t, s.f_max)
    top = float(np.nanmax(s.f_max[:, 0]))
    ax = axes[0]
    ax.step(s.t, s.f_max[:, 0], where="post", color="k", ls="--", lw=1.2, label=r"$f_{max}$ (raw)")
    ax.plot(s.t, s.f_bar[:, 0], color="C0", lw=1.5, label=r"$\bar f$ (smoothed)")
    ax.set_ylabel("force limit [N]")
    ax.set_ylim(-2, top + 6)
    ax.set_title(title, loc="left")
    ax.legend(loc="upper right", framealpha=0.9)
    ax = axes[1]
    fn = normal_force(s, params)
    fref = params["whole_body_controller"]["force_reference"]
    ax.step(s.t, s.f_max[:, 0], where="post", color="k", ls="--", lw=1.0, label=r"$f_{max}$ (raw)")
    ax.plot(s.t, fn, color="C3", lw=1.2, label="measured normal force")
    ax.axhline(fref, color="C2", lw=0.8, ls="-.", label=rf"$F_{{ref}}$ = {fref:g} N")
    ex = a.metrics.get("max_force_above_fmax")
    ax.set_title(rf"(b) contact force; max above $f_{{max}}$: {ex:+.3f} N" if ex is not None
                 else "(b) contact force", loc="left")
    ax.set_ylabel("contact force [N]")
    late = fn[s.t >= 0.2]
    ax.set_ylim(-2, max(top, float(np.nanmax(late)) if late.size else top) + 6)
    ax.legend(loc="upper right", framealpha=0.9)
    tr, r = rate(s)
    for j in range(s.tau.shape[1]):
        axes[2].plot(s.t, s.tau[:, j], color=JOINT_COLOURS[j % 7], lw=0.9)
        axes[3].plot(tr, np.abs(r[:, j]), color=JOINT_COLOURS[j % 7], lw=0.7)
    axes[2].set_ylabel("τ [N m]")
    axes[2].set_title("(c) joint torques", loc="left")
    axes[3].set_yscale("log")
    axes[3].set_ylim(0.03, 3e4)
    axes[3].axhline(TAU_DOT_YARDSTICK, color="k", lw=0.8, ls="--")
    axes[3].set_ylabel("|τ̇| [N m/s]")
    axes[3].set_title(f"(d) |τ̇| per joint; max {a.metrics['max_abs_tau_dot']:.1f} N m/s "
                      f"at t = {a.metrics['peak_tau_dot_time']:.3f} s", loc="left")
    axes[3].set_xlabel("t [s]")
    for ax in axes:
        mark(ax, jumps, s.t[0])


def fig_e1(an: dict[str, RunAnalysis], path: Path) -> Path | None:
    keys = [k for k in ("e1_baseline", "e1_mpc") if k in an and an[k].series is not None]
    if not keys:
        return None
    style()
    fig, axes = plt.subplots(4, len(keys), figsize=(5.75 * len(keys), 10.5), sharex="col",
                             squeeze=False)
    for c, k in enumerate(keys):
        _e1_column(axes[:, c], an[k], "(a) " + E1_TITLES.get(k, k))
    lims = [ax.get_ylim() for ax in axes[2]]
    for ax in axes[2]:   # the same torque axis in both columns
        ax.set_ylim(min(lo for lo, _ in lims), max(hi for _, hi in lims))
    joints = [Line2D([], [], color=JOINT_COLOURS[j], lw=1.2, label=f"joint {j + 1}") for j in range(7)]
    joints.append(Line2D([], [], color="k", lw=0.8, ls="--", label=f"{TAU_DOT_YARDSTICK:g} N m/s"))
    fig.legend(handles=joints, loc="lower center", ncol=8, frameon=False)
    fig.suptitle("E1: pushing on a fixed box under a discontinuous contact force limit "
                 "(dotted: jumps of f_max; grey: outside the metrics window)")
    fig.tight_layout(rect=(0, 0.03, 1, 0.97))
    return save(fig, path)


def _method_label(a: RunAnalysis) -> str:
    if a.row.role == "alternative":
        return a.row.method
    return {"e1_baseline": "baseline (none)", "e1_mpc": "MPC (eq. 14)"}.get(a.key, a.row.label)


_ALT_MARKERS = {"linear_ramp": "P", "quintic": "X", "ruckig": "*", "lowpass": "h"}


def _method_style(a: RunAnalysis) -> dict:
    if a.row.role == "alternative":
        return dict(marker=_ALT_MARKERS.get(a.row.method, "s"), color="C1", s=70)
    if a.row.experiment == "E1":
        return dict(marker="o" if a.key == "e1_baseline" else "s", color="C3" if a.key ==
                    "e1_baseline" else "C0", s=55)
    st = ROW_STYLE.get(row_tail(a.key), {})
    return dict(marker=st.get("marker", "o"), color=st.get("color", "C0"), s=55)


def _methods_panel(ax, items, name: str, scale: float, ylabel: str, title: str) -> None:
    for a in items:
        y = a.metrics.get(name)
        if y is None:
            continue
        ax.scatter([a.metrics["max_abs_tau_dot"]], [y * scale], zorder=3, edgecolors="k",
                   linewidths=0.5, label=_method_label(a), **_method_style(a))
    ax.set_xscale("log")
    ax.axvline(TAU_DOT_YARDSTICK, color="k", ls="--", lw=0.8)
    ax.set_xlabel(r"max $|\dot\tau|$ [N m/s] (log)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, loc="left")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, frameon=False)


def fig_methods(an: dict[str, RunAnalysis], path: Path) -> Path | None:
    e1 = [a for k, a in an.items() if k.startswith("e1_") and a.metrics]
    e2 = [a for k, a in an.items() if a.metrics and (k in TABLE_I.keys[:4] or (
        k.startswith(TABLE_I.prefix + "_") and a.row.role == "alternative"))]
    if not e1 and not e2:
        return None
    style()
    fig, axes = plt.subplots(1, 2, figsize=(11.5, 5.6))
    _methods_panel(axes[0], e1, "max_force_above_fmax", 1.0,
                   r"contact force above the original $f_{max}$ [N]",
                   "E1: torque rate against force-limit violation")
    axes[0].axhline(FORCE_TOLERANCE, color="C3", lw=0.8, ls=":")
    _methods_panel(axes[1], e2, "min_obstacle_distance", 1000.0,
                   "min distance to the real obstacle [mm]",
                   f"E2 ({TABLE_I.scenario}): torque rate against clearance")
    axes[1].axhline(0.0, color="C3", lw=0.8, ls=":")
    fig.suptitle("All methods (dashed: 1000 N m/s per joint; dotted: the E1 tolerance "
                 f"{FORCE_TOLERANCE:g} N and contact with the real obstacle)")
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    return save(fig, path)


def make_figures(results: str | Path, an: dict[str, RunAnalysis]) -> list[Path]:
    """Every figure that the finished runs allow; their paths."""
    root = Path(results)
    out = [fig_e1(an, root / "fig09_10_e1_force.png")]
    for table in E2_TABLES:
        out += [fig_e2_path(an, table, root / f"fig11_{table.prefix}_path.png"),
                fig_e2_rows(an, table, root / f"fig12_{table.prefix}_rows.png")]
    out.append(fig_methods(an, root / "fig_methods.png"))
    return [p for p in out if p is not None]
