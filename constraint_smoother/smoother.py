"""The constraint smoother core (no ROS): previews in, smoothed bounds out, one MPC step per call.

Methods: ``none`` (the raw bound now, zero derivatives: the baseline), ``mpc`` (eq. 14 for
force limits, eq. 19 for obstacles), ``mpc_dynamic`` (eq. 14 for force limits, eq. 20-21 for
obstacles), and the alternatives of :mod:`.alternatives` (``linear_ramp``, ``quintic``,
``ruckig``, ``lowpass``; per bound and per obstacle axis, couplings ignored). ``obstacle_formulation`` = ``per_axis`` (the paper's one-sided constraint) or
``sphere`` (geometry-free: a smoothed radius that contains the real sphere).

Bad input never raises: :meth:`ConstraintSmoother.set_force_preview` /
:meth:`set_obstacle_preview` return a reason (str) when they refuse a preview, and the last good
preview is kept; each step's events (fallbacks, extended previews, ids appearing or vanishing)
are in :attr:`events`.
"""

from __future__ import annotations


import numpy as np

from smooth_constraint_control.contract.bounds import (ForceLimitPreview, ObstaclePreview,
                                              SmoothedForceLimits, SmoothedObstacles)

from .alternatives import ALTERNATIVES, UpperBoundAlternative
from .config import SmootherConfig
from .force_limit_mpc import ForceLimitMpc
from .obstacle_mpc import ObstacleMpc
from .preview_check import force_preview_problem, obstacle_preview_problem
from .sampling import interval_values
from .solvers import banded_box_qp as box

# tuning of the alternatives on an obstacle axis (their force defaults are in alternatives.py)
OBSTACLE_ALTERNATIVE = dict(ramp_rate=1.0, v_max=1.0, a_max=10.0, j_max=200.0)


class ConstraintSmoother:
    """One instance per run: previews in (``set_*_preview``), one MPC step per call
    (``step_force(t)``, ``step_obstacles(t)``, lockstep or free-running), events out."""

    def __init__(self, config: SmootherConfig):
        self.cfg = config
        if "banded" in (config.force_form, config.obstacle_solver):
            box.warm_up()    # the compiled box-QP loop loaded before the first step, not in it
        self.force_preview: ForceLimitPreview | None = None
        self.obstacle_preview: ObstaclePreview | None = None
        self.events: list[str] = []
        self._force = None
        self._obst: dict[str, ObstacleMpc] = {}
        self._last = {"force": None, "obstacles": None}     # (t, output) of the last step

    # -- inputs ----------------------------------------------------------------------------
    def set_force_preview(self, p: ForceLimitPreview, now: float | None = None) -> str | None:
        """Keep ``p`` unless it is bad (:mod:`.preview_check`; ``now`` = sim time, None: no time
        checks); return the reason when refused (the last good preview is kept)."""
        why = force_preview_problem(self.cfg, p, now, self.force_preview)
        if why:
            return f"force_limit_preview refused: {why}; last good preview kept"
        self._note_ids("force bound", self.cfg.force_bound_ids, p.ids, self.force_preview)
        self.force_preview = p
        return None

    def set_obstacle_preview(self, p: ObstaclePreview, now: float | None = None) -> str | None:
        """Keep ``p`` unless it is bad (:mod:`.preview_check`); return the reason when refused."""
        why = obstacle_preview_problem(self.cfg, p, now, self.obstacle_preview)
        if why:
            return f"obstacle_preview refused: {why}; last good preview kept"
        self._note_ids("obstacle", self.cfg.obstacle_ids, p.ids, self.obstacle_preview)
        self.obstacle_preview = p
        return None

    def _note_ids(self, what, wanted, ids, last) -> None:
        if last is not None and set(ids) != set(last.ids):
            new, gone = sorted(set(ids) - set(last.ids)), sorted(set(last.ids) - set(ids))
            self.events.append(f"{what} preview ids changed (new {new}, gone {gone}); "
                               f"only the configured ids {list(wanted)} are smoothed")

    # -- one MPC step -------------------------------------------------------------------------
    def _repeat(self, kind: str, t: float):
        """The last output again if t is not after the last step (a stale or repeated stamp)."""
        last = self._last[kind]
        if last is None or t > last[0] + 1e-9:
            return None
        if t < last[0] - 1e-9:
            self.events.append(f"{kind} step at t={t:.3f} before the last one ({last[0]:.3f}): "
                               f"last output repeated")
        return last[1]

    def _step(self, kind: str, preview, what: str, t: float, compute):
        """The steps' common frame: None before the first good preview, the last output again
        for a stale or repeated stamp, the extension noted, ``compute(preview, t)`` kept as the
        last output."""
        if preview is None:
            return None
        rep = self._repeat(kind, t)
        if rep is not None:
            return rep
        self._note_extension(preview.stamp, t, what)
        out = compute(preview, t)
        self._last[kind] = (t, out)
        return out

    def step_force(self, t: float) -> SmoothedForceLimits | None:
        """One step of the force-limit smoothing at t (None before the first good preview)."""
        return self._step("force", self.force_preview, "force_limit_preview", t, self._force_output)

    def step_obstacles(self, t: float) -> SmoothedObstacles | None:
        """One step of the obstacle smoothing at t (None before the first good preview)."""
        return self._step("obstacles", self.obstacle_preview, "obstacle_preview", t,
                          self._obstacle_output)

    def _force_output(self, p: ForceLimitPreview, t: float) -> SmoothedForceLimits:
        cfg = self.cfg
        cols = [p.ids.index(i) for i in cfg.force_bound_ids]
        if not cols:                                   # no force bound configured
            return SmoothedForceLimits(t, (), [0.0], np.zeros((1, 0)), np.zeros((1, 0)))
        if cfg.method == "none":
            now = p.at(t)[cols]
            out = SmoothedForceLimits(t, cfg.force_bound_ids, [0.0], now[None, :],
                                      np.zeros((1, len(cols))))
        elif cfg.method in ALTERNATIVES:
            w = interval_values(p.stamp + p.times, p.values[:, cols], t, cfg.mpc_step, cfg.horizon_steps, np.minimum)
            if self._force is None:
                self._force = [UpperBoundAlternative(cfg.method, cfg.mpc_step, lower=0.0) for _ in cols]
            vr = np.array([alt.step(w[:, i]) for i, alt in enumerate(self._force)]).reshape(-1, 2)
            out = SmoothedForceLimits(t, cfg.force_bound_ids, [0.0], vr[None, :, 0], vr[None, :, 1])
        else:
            if self._force is None:
                self._force = ForceLimitMpc(cfg.force_bound_ids, cfg.horizon_steps, cfg.mpc_step, cfg.gamma,
                                            cfg.coupling, form=cfg.force_form, margin=cfg.margin)
            out, rep = self._force.step(p, t)
            self.events.extend(rep.events)
        return out

    def _obstacle_output(self, p: ObstaclePreview, t: float) -> SmoothedObstacles:
        cfg = self.cfg
        ids, n = cfg.obstacle_ids, len(cfg.obstacle_ids)
        cols = [p.ids.index(i) for i in ids]
        tabs = p.stamp + p.times
        if cfg.method == "none":
            z = np.zeros((1, n, 3))
            return SmoothedObstacles(t, ids, [0.0], p.at(t)[cols][None], z, z)
        if cfg.method in ALTERNATIVES:
            return self._alternative_obstacles(p, cols, tabs, t)
        return self._mpc_obstacles(p, cols, tabs, t)

    def _alternative_obstacles(self, p, cols, tabs, t):
        cfg, ids = self.cfg, self.cfg.obstacle_ids
        n = len(ids)
        sides = np.array([cfg.sides(k) for k in range(n)]).reshape(n, 3)
        pos, vel = np.zeros((1, n, 3)), np.zeros((1, n, 3))
        for k, oid in enumerate(ids):
            y = -sides[k] * p.positions[:, cols[k]]                         # upper bound y ≤ -s·c
            w = interval_values(tabs, y, t, cfg.mpc_step, cfg.horizon_steps, np.minimum)
            alts = self._obst.setdefault(oid, [UpperBoundAlternative(cfg.method, cfg.mpc_step, **OBSTACLE_ALTERNATIVE)
                                               for _ in range(3)])
            for a in range(3):
                y0, r0 = alts[a].step(w[:, a])
                pos[0, k, a], vel[0, k, a] = -sides[k, a] * y0, -sides[k, a] * r0
        return SmoothedObstacles(t, ids, [0.0], pos, vel, np.zeros_like(pos))

    def _mpc_obstacles(self, p, cols, tabs, t):
        cfg, ids = self.cfg, self.cfg.obstacle_ids
        outs = []
        for k, oid in enumerate(ids):
            if oid not in self._obst:
                self._obst[oid] = ObstacleMpc(
                    cfg.obstacle_radii[k], cfg.horizon_steps, cfg.mpc_step, cfg.alpha, cfg.beta,
                    cfg.sides(k), dynamic=cfg.method == "mpc_dynamic",
                    lam=cfg.lambda_, formulation=cfg.obstacle_formulation,
                    overshoot_cap=cfg.overshoot_cap, radius_rate_weight=cfg.radius_rate_weight,
                    solver=cfg.obstacle_solver,
                    radius_form="sparse" if cfg.force_form == "banded" else cfg.force_form)
            out = self._obst[oid].step(tabs, p.positions[:, cols[k]], t)
            self.events.extend(out.report.events)
            outs.append(out)
        if not outs:                                   # no obstacle configured
            z = np.zeros((1, 0, 3))
            return SmoothedObstacles(t, ids, [0.0], z, z, z)
        stack = lambda f: np.stack([getattr(o, f) for o in outs], axis=1)  # noqa: E731
        sphere = cfg.obstacle_formulation == "sphere"
        return SmoothedObstacles(t, ids, outs[0].times, stack("positions"), stack("velocities"),
                                 stack("accelerations"), stack("radii") if sphere else None,
                                 stack("radius_rates") if sphere else None)

    def _note_extension(self, stamp, t, what):
        """A preview used more than one MPC step after its stamp: it ends before the horizon.
        (Free-running, the smoother steps up to T after the latest preview: expected, silent.)"""
        if t > stamp + self.cfg.mpc_step + 1e-9:
            self.events.append(f"{what} stamped {stamp:.3f} s used at {t:.3f} s: it is shorter than "
                               f"the horizon by {t - stamp:.3f} s, extended with its last value")

    def pop_events(self) -> list[str]:
        """The events since the last call (fallbacks, extended previews, ids changing)."""
        ev, self.events = self.events, []
        return ev


# -- in-process runs over a full schedule (tests, benchmarks) ------------------------------------
def preview_of(sched_t, sched_v, t: float, preview_horizon: float):
    """ZOH breakpoints of a schedule over [t, t + N_T]: the value at t, then every entry in
    (t, t + N_T] at its exact offset (the sim_bridge's preview, scenario.ScenarioPlayer)."""
    sched_t = np.asarray(sched_t, float)
    k0 = max(int(np.searchsorted(sched_t, t, side="right")) - 1, 0)
    sel = np.flatnonzero((sched_t > t) & (sched_t <= t + preview_horizon))
    times = np.concatenate([[0.0], sched_t[sel] - t])
    vals = np.concatenate([np.asarray(sched_v)[k0:k0 + 1], np.asarray(sched_v)[sel]])
    return times, vals


def _run(smoother: ConstraintSmoother, preview, set_preview, step, ids, sched_t, sched_v,
         t_end: float, t_start: float) -> list:
    out = []
    T = smoother.cfg.mpc_step
    for k in range(int(round(t_start / T)), int(round(t_end / T))):
        t = round(k * T, 9)
        times, vals = preview_of(sched_t, sched_v, t, smoother.cfg.preview_horizon)
        set_preview(preview(t, ids, times, vals))
        out.append(step(t))
    return out


def run_force(smoother: ConstraintSmoother, ids, sched_t, sched_v, t_end: float, t_start: float = 0.0):
    """Lockstep run on [t_start, t_end): a preview every T from the schedule (sched_v (K, n)) and
    one step; the outputs."""
    return _run(smoother, ForceLimitPreview, smoother.set_force_preview, smoother.step_force, ids,
                sched_t, sched_v, t_end, t_start)


def run_obstacles(smoother: ConstraintSmoother, ids, sched_t, sched_c, t_end: float, t_start: float = 0.0):
    """Lockstep run for obstacles: sched_c (K, n, 3)."""
    return _run(smoother, ObstaclePreview, smoother.set_obstacle_preview, smoother.step_obstacles,
                ids, sched_t, sched_c, t_end, t_start)
