"""Fig. 11 and Fig. 12 of the main job (paper §IV.B), one pair per E2 scenario (``rows.E2_TABLES``).

- ``fig11_<prefix>_path.png`` (Fig. 11): (a) the scene to scale in the plane where the jump and the
  avoidance happen (the sinusoid axis y and the vertical z: the sphere moves along y and the tool,
  stopped, rises over it by a few mm; x stays within 0.1 mm): the reference, the sphere before and
  after each jump, every row's tool path with its position at the jump instants; (b) the same
  along the sinusoid axis against time around the jump: each row's tool, the near surface of its
  smoothed sphere, the real sphere's near surface, the jump instants.
- ``fig12_<prefix>_rows.png`` (Fig. 12): one row of panels per Table I row, lettered (a)-(d) as
  the paper's for (i)-(iv), (e) the floor row: the tool and the spheres along the sinusoid axis,
  the distance robot – real obstacle, the joint torques, |τ̇| per joint on one log axis shared by
  every row (so the rows compare, and the start-up transient does not set the scale).

The jump times (read from the recorded raw bounds) are dotted vertical lines; the grey band t < 1 s
lies outside the metrics window.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from smooth_constraint_control.qp_support import fixed_order as fo

from .analysis import T_START, TAU_DOT_YARDSTICK, RunAnalysis, run_robot, scenario_and_params
from .plotting import (JOINT_COLOURS, PANEL, ROW_STYLE, ROW_TITLE, jump_times, mark, plt, rate,
                       row_tail, save, style)
from .rows import E2Table


def _params(a: RunAnalysis) -> dict:
    return scenario_and_params(a.record)[1]


def _axis(a: RunAnalysis) -> np.ndarray:
    e = np.asarray(_params(a)["whole_body_controller"]["sinusoid_axis"], float)
    return e / fo.norm(e)


def _radius(a: RunAnalysis) -> float:
    return float(scenario_and_params(a.record)[0].obstacle_radii[0])


def _side(a: RunAnalysis, e: np.ndarray) -> float:
    """+1 if the sphere is on the +e side of the tool (its near surface is centre − r), else −1."""
    s = a.series
    return float(np.sign(fo.dot(np.nanmean(s.obstacles[:, 0, :] - a.tool, axis=0), e)) or 1.0)


def _near(a: RunAnalysis, e: np.ndarray, smoothed: bool) -> np.ndarray:
    """The sphere's surface facing the tool, along e: centre ∓ radius."""
    s = a.series
    if smoothed:
        return fo.matmul(s.obstacles_smoothed[:, 0, :], e) - _side(a, e) * s.radii_smoothed[:, 0]
    return fo.matmul(s.obstacles[:, 0, :], e) - _side(a, e) * _radius(a)


def _keys(an: dict[str, RunAnalysis], table: E2Table) -> list[str]:
    return [k for k in table.keys if k in an and an[k].series is not None]


def _spheres(ax, a0: RunAnalysis, jumps: list[float], label: bool) -> None:
    """The real sphere at each of its positions (a section through its centre)."""
    s0 = a0.series
    edges = [s0.t[0], *jumps, s0.t[-1]]
    r = _radius(a0)
    seen: dict[tuple, list[str]] = {}
    for t0, t1 in zip(edges[:-1], edges[1:]):
        c = tuple(np.round(s0.obstacles[int(np.searchsorted(s0.t, t0)), 0, :], 9))
        seen.setdefault(c, []).append(f"{t0:.1f}–{t1:.1f} s")
    for c, when in seen.items():
        ax.add_patch(Circle((c[1], c[2]), r, fc="C3", ec="C3", alpha=0.18, lw=1.0))
        if label:
            ax.annotate("real sphere\n" + ",\n".join(when), (c[1], c[2]), fontsize=10,
                        ha="center", va="center")


def _paths(ax, an: dict[str, RunAnalysis], keys: list[str], jumps: list[float]) -> None:
    a0 = an[keys[0]]
    ax.plot(a0.reference[:, 1], a0.reference[:, 2], color="k", lw=0.8, ls=(0, (4, 3)), zorder=4)
    for k in keys:
        a, tail = an[k], row_tail(k)
        st = ROW_STYLE.get(tail, {})
        floor = tail == "floor"
        ax.plot(a.tool[:, 1], a.tool[:, 2], color=st.get("color"), ls=st.get("ls"),
                lw=4.0 if floor else 1.5, alpha=0.35 if floor else 1.0, zorder=2 if floor else 3)
        for tj in jumps:
            j = int(np.searchsorted(a.series.t, tj))
            ax.plot(a.tool[j, 1], a.tool[j, 2], marker=st.get("marker", "o"), ms=7, ls="none",
                    color=st.get("color"), mec="k", mew=0.5, zorder=5)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("y [m] (sinusoid axis)")
    ax.set_ylabel("z [m]")
    ax.grid(True, lw=0.3, alpha=0.5)


def _closest_part(robot, q, centre, radius: float):
    """(centre, radius) of ``robot``'s spherical collision primitive nearest the sphere at q, or
    None if the nearest one is not a sphere."""
    dist = robot.sphere_distances(q, centre, radius)
    i = int(np.argmin([d for _, d in dist]))
    gmodel = robot.collision_model
    geom = gmodel.geometryObjects[i]
    if not hasattr(geom.geometry, "radius") or hasattr(geom.geometry, "halfLength"):
        return None
    data, gdata = robot.model.createData(), gmodel.createData()
    pin.updateGeometryPlacements(robot.model, data, gmodel, gdata, np.asarray(q, float))
    return gdata.oMg[i].translation.copy(), float(geom.geometry.radius)


def _zoom(ax, an: dict[str, RunAnalysis], keys: list[str], jumps: list[float]) -> None:
    """(b) of Fig. 11: the contact, to scale, with each smoothed row's sphere at its peak τ̇."""
    a0 = an[keys[0]]
    _spheres(ax, a0, jumps, label=False)
    for k in keys:
        a, tail = an[k], row_tail(k)
        if tail in ("i", "floor") or a.metrics.get("peak_tau_dot_time") is None:
            continue
        j = int(np.searchsorted(a.series.t, a.metrics["peak_tau_dot_time"]))
        c = a.series.obstacles_smoothed[j, 0]
        ax.add_patch(Circle((c[1], c[2]), a.series.radii_smoothed[j, 0], fc="none",
                            ec=ROW_STYLE[tail]["color"], ls=ROW_STYLE[tail]["ls"], lw=1.2))
    first = jumps[0] if jumps else a0.series.t[len(a0.series.t) // 2]
    j = int(np.searchsorted(a0.series.t, first))
    r = _radius(a0)
    part = _closest_part(run_robot(_params(a0)), a0.series.q[j], a0.series.obstacles[j, 0], r)
    if part is not None:
        ax.add_patch(Circle((part[0][1], part[0][2]), part[1], fc="0.6", ec="k", alpha=0.5, lw=0.8))
        ax.annotate(f"robot part nearest the\nsphere at {first:g} s, row (i)",
                    (part[0][1], part[0][2] + part[1]), xytext=(0, 8), textcoords="offset points",
                    ha="center", va="bottom", fontsize=10)
    _paths(ax, an, keys, jumps)
    y0, z0 = a0.tool[j, 1], a0.tool[j, 2]
    c = a0.series.obstacles[j, 0]
    near = c[1] - r if c[1] > y0 else c[1] + r          # the sphere's surface facing the tool
    lo, hi = min(y0, near), max(y0, near)
    ax.set_xlim(lo - 0.025, hi + 0.025)
    inside = (a0.tool[:, 1] >= lo - 0.025) & (a0.tool[:, 1] <= hi + 0.025)
    top = max(float(np.max(an[k].tool[inside, 2])) if np.any(inside) else z0 for k in keys)
    ax.set_ylim(z0 - 0.035, max(z0 + 0.06, top + 0.01))
    ax.set_title("(b) the contact, to scale (circles: the\nsmoothed spheres at each row's peak)",
                 loc="left")


def _scene(ax, an: dict[str, RunAnalysis], keys: list[str]) -> list[float]:
    """(a) of Fig. 11: the y-z plane to scale."""
    s0 = an[keys[0]].series
    jumps = jump_times(s0.t, s0.obstacles.reshape(len(s0.t), -1))
    _spheres(ax, an[keys[0]], jumps, label=True)
    _paths(ax, an, keys, jumps)
    ax.set_title("(a) the y–z plane, where the sphere jumps and the tool avoids it (to scale)",
                 loc="left")
    return jumps


def _along_axis(ax, an: dict[str, RunAnalysis], keys: list[str], jumps: list[float]) -> None:
    """(c) of Fig. 11: along the sinusoid axis, around the first jump."""
    a0 = an[keys[0]]
    e = _axis(a0)
    s0 = a0.series
    first = jumps[0] if jumps else s0.t[len(s0.t) // 2]
    w = (s0.t >= first - 0.9) & (s0.t <= first + 0.7)
    ax.step(s0.t[w], _near(a0, e, False)[w], where="post", color="C3", lw=2.0, alpha=0.6)
    for k in keys:
        a, tail = an[k], row_tail(k)
        st = ROW_STYLE.get(tail, {})
        floor = tail == "floor"
        ax.plot(a.series.t[w], fo.matmul(a.tool, e)[w], color=st.get("color"), ls=st.get("ls"),
                lw=4.0 if floor else 1.6, alpha=0.35 if floor else 1.0, zorder=2 if floor else 3)
        if tail not in ("i", "floor"):
            ax.plot(a.series.t[w], _near(a, e, True)[w], color=st.get("color"), ls=st.get("ls"),
                    lw=0.9, alpha=0.8)
    ax.plot(s0.t[w], fo.matmul(a0.reference, e)[w], color="k", lw=0.8, ls=(0, (4, 3)), zorder=4)
    mark(ax, jumps, s0.t[0], window=False)
    after = _near(a0, e, False)[w][-1]
    tool = np.concatenate([fo.matmul(an[k].tool, e)[w] for k in keys])
    ax.set_ylim(min(np.nanmin(tool), after) - 0.015, max(np.nanmax(tool), after) + 0.015)
    ax.set_xlim(s0.t[w][0], s0.t[w][-1])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("y [m]")
    ax.set_title("(c) along y: thick = tool, thin = its\nsmoothed sphere's near surface", loc="left")


def fig_e2_path(an: dict[str, RunAnalysis], table: E2Table, path: Path) -> Path | None:
    keys = _keys(an, table)
    if not keys:
        return None
    style()
    fig = plt.figure(figsize=(11.5, 8.2))
    grid = fig.add_gridspec(2, 2, height_ratios=[0.75, 1.6])
    axes = [fig.add_subplot(grid[0, :]), fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1])]
    jumps = _scene(axes[0], an, keys)
    _zoom(axes[1], an, keys, jumps)
    _along_axis(axes[2], an, keys, jumps)
    handles = [Line2D([], [], color=ROW_STYLE[row_tail(k)]["color"], ls=ROW_STYLE[row_tail(k)]["ls"],
                      marker=ROW_STYLE[row_tail(k)]["marker"], lw=1.5, label=ROW_TITLE[row_tail(k)])
               for k in keys if row_tail(k) in ROW_STYLE]
    handles += [Line2D([], [], color="k", lw=0.8, ls=(0, (4, 3)), label="reference"),
                Line2D([], [], color="C3", lw=2.0, alpha=0.6, label="real sphere")]
    fig.legend(handles=handles, loc="lower center", ncol=4, frameon=False,
               title="markers: the tool at the jumps (" + ", ".join(f"{x:g}" for x in jumps)
               + " s)")
    fig.suptitle(f"Fig. 11: {table.title} ({table.scenario})")
    fig.tight_layout(rect=(0, 0.1, 1, 0.97))
    return save(fig, path)


def _position(ax, a: RunAnalysis, jumps) -> None:
    e = _axis(a)
    s = a.series
    ax.plot(s.t, fo.matmul(a.tool, e), color="k", lw=1.3)
    ax.plot(s.t, fo.matmul(a.reference, e), color="0.55", ls=(0, (4, 3)), lw=1.0)
    ax.plot(s.t, _near(a, e, True), color="C1", lw=1.5)
    ax.step(s.t, _near(a, e, False), where="post", color="C3", lw=1.0, ls="--")
    ref = fo.matmul(a.reference, e)
    ax.set_ylim(np.nanmin(ref) - 0.06, np.nanmax(ref) + 0.06)
    ax.set_ylabel("y [m]")
    mark(ax, jumps, s.t[0])


def _distance(ax, a: RunAnalysis, jumps, d_safe: float) -> None:
    s = a.series
    if a.distance is not None:
        ax.plot(s.t, 1000 * a.distance, color="k", lw=1.2)
    ax.set_yscale("symlog", linthresh=10.0)
    ax.set_ylim(-20.0, 1000.0)
    ax.axhline(0.0, color="C3", lw=0.8)
    ax.axhline(1000 * d_safe, color="C3", lw=0.8, ls=":")
    ax.set_ylabel("distance [mm]")
    mark(ax, jumps, s.t[0])


def _torques(ax_tau, ax_rate, a: RunAnalysis, jumps, tau_lim: float) -> None:
    s = a.series
    tr, r = rate(s)
    for j in range(s.tau.shape[1]):
        ax_tau.plot(s.t, s.tau[:, j], color=JOINT_COLOURS[j % 7], lw=0.9)
        ax_rate.plot(tr, np.abs(r[:, j]), color=JOINT_COLOURS[j % 7], lw=0.7)
    ax_tau.set_ylim(-tau_lim, tau_lim)
    ax_tau.set_ylabel("τ [N m]")
    ax_rate.set_yscale("log")
    ax_rate.set_ylim(0.3, 2e5)
    ax_rate.axhline(TAU_DOT_YARDSTICK, color="k", lw=0.8, ls="--")
    ax_rate.set_ylabel("|τ̇| [N m/s]")
    for ax in (ax_tau, ax_rate):
        mark(ax, jumps, s.t[0])


def _row_title(a: RunAnalysis, key: str) -> str:
    m = a.metrics
    tail = row_tail(key)
    d = m.get("min_obstacle_distance")
    return (f"{PANEL.get(tail, '')} {ROW_TITLE.get(tail, key)}:  max |τ̇| = "
            f"{m['max_abs_tau_dot']:.0f} N m/s at t = {m['peak_tau_dot_time']:.3f} s,  max |τ| = "
            f"{m['max_abs_tau']:.1f} N m,  max |τ − g(q)| = {m['max_abs_tau_minus_g']:.1f} N m"
            + (f",  min distance {1000 * d:+.1f} mm" if d is not None else ""))


def _legend(sub) -> None:
    items = [Line2D([], [], color="k", lw=1.3, label="tool"),
             Line2D([], [], color="0.55", ls=(0, (4, 3)), lw=1.0, label="reference"),
             Line2D([], [], color="C1", lw=1.5, label="smoothed sphere, near surface"),
             Line2D([], [], color="C3", lw=1.0, ls="--", label="real sphere, near surface"),
             Line2D([], [], color="C3", lw=0.8, ls=":", label="d_safe"),
             Line2D([], [], color="k", lw=0.8, ls="--", label=f"{TAU_DOT_YARDSTICK:g} N m/s"),
             *(Line2D([], [], color=JOINT_COLOURS[j], lw=1.2, label=f"joint {j + 1}")
               for j in range(7))]
    sub.legend(handles=items, loc="lower center", ncol=7, frameon=False)


def fig_e2_rows(an: dict[str, RunAnalysis], table: E2Table, path: Path) -> Path | None:
    keys = _keys(an, table)
    if not keys:
        return None
    style()
    fig = plt.figure(figsize=(11.5, 2.45 * len(keys) + 1.1))
    subs = fig.subfigures(len(keys) + 1, 1, height_ratios=[0.45] + [1.0] * len(keys))
    header, subs = subs[0], subs[1:]
    tau_lim = 1.1 * max(float(np.abs(an[k].series.tau).max()) for k in keys)
    for sub, k in zip(subs, keys):
        a = an[k]
        s = a.series
        jumps = jump_times(s.t, s.obstacles.reshape(len(s.t), -1))
        axes = sub.subplots(1, 4, sharex=True)
        _position(axes[0], a, jumps)
        _distance(axes[1], a, jumps, float(_params(a)["whole_body_controller"]["safety_distance"]))
        _torques(axes[2], axes[3], a, jumps, tau_lim)
        for ax in axes:
            ax.set_xlim(s.t[0], s.t[-1])
            ax.set_xlabel("t [s]" if k == keys[-1] else "")
        sub.suptitle(_row_title(a, k), x=0.01, ha="left", fontsize=10.5)
        sub.subplots_adjust(left=0.06, right=0.99, wspace=0.32, top=0.84, bottom=0.2)
    _legend(header)
    header.suptitle(f"Fig. 12: {table.title} ({table.scenario}); dotted: the jumps; grey: before "
                    f"the metrics window (t < {T_START:g} s)", fontsize=11)
    return save(fig, path)
