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

from dataclasses import dataclass, field

import numpy as np

from smooth_constraint_control.bounds import (ForceLimitPreview, ObstaclePreview,
                                              SmoothedForceLimits, SmoothedObstacles)

from .alternatives import ALTERNATIVES, UpperBoundAlternative
from .force_limit_mpc import ForceLimitMpc
from .obstacle_mpc import ObstacleMpc
from .sampling import interval_values

METHODS = ("none", "mpc", "mpc_dynamic") + ALTERNATIVES
FUTURE_TOL = 1.0     # [s] a preview stamped further ahead than this is refused


@dataclass
class SmootherConfig:
    method: str = "mpc"
    T: float = 0.01
    horizon: float = 1.5
    alpha: float = 1e5
    beta: float = 1.0
    gamma: float = 0.1
    lam: float = 0.01
    force_bound_ids: tuple = ("contact_normal",)
    coupling: np.ndarray | None = None
    obstacle_ids: tuple = ("obstacle_1",)
    obstacle_radii: tuple = (0.05,)
    obstacle_sides: tuple = (-1.0, -1.0, 1.0)     # 3 per obstacle id
    obstacle_formulation: str = "per_axis"
    radius_rate_weight: float = 0.1
    margin: float = 1e-6

    @property
    def N(self) -> int:
        return int(round(self.horizon / self.T))

    def validate(self) -> str | None:
        """None if usable, else the reason."""
        if self.method not in METHODS:
            return f"method must be one of {METHODS}, got {self.method!r}"
        for name in ("T", "horizon", "alpha", "beta", "gamma", "lam", "radius_rate_weight"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                return f"{name} must be a finite number > 0, got {v}"
        if abs(self.horizon / self.T - self.N) > 1e-6 or self.N < 4:
            return f"horizon {self.horizon} s must be a multiple (>= 4) of T = {self.T} s"
        if self.obstacle_formulation not in ("per_axis", "sphere"):
            return "obstacle_formulation must be 'per_axis' or 'sphere'"
        if len(self.obstacle_radii) != len(self.obstacle_ids):
            return "obstacle_radii needs one radius per obstacle id"
        if any(not (np.isfinite(r) and r >= 0) for r in self.obstacle_radii):
            return "obstacle radii must be finite and >= 0"
        if len(self.obstacle_sides) != 3 * len(self.obstacle_ids):
            return "obstacle_sides needs 3 values (x, y, z side: -1 or +1) per obstacle id"
        if any(s not in (-1.0, 1.0) for s in self.obstacle_sides):
            return "obstacle_sides must be -1 or +1"
        if self.coupling is not None:
            C = np.asarray(self.coupling, float)
            if C.ndim != 2 or C.shape[1] != len(self.force_bound_ids) or not np.all(np.isfinite(C)):
                return (f"coupling matrix must be finite with {len(self.force_bound_ids)} columns "
                        f"(one per force bound id)")
        return None


def config_from_parameters(p: dict) -> SmootherConfig:
    """SmootherConfig from the node's parameter values (config/smoother.yaml names) (raises ValueError with a reason)."""
    shape = list(p["coupling_shape"])
    flat = np.asarray(p["coupling_matrix"], float)
    if len(shape) != 2 or shape[0] * shape[1] != flat.size:
        raise ValueError(f"coupling_matrix has {flat.size} values for shape {shape}")
    C = flat.reshape(shape)
    C = C[np.any(C != 0, axis=1)]
    ids = tuple(p["force_bound_ids"])
    if C.shape[0] and C.shape[1] != len(ids):
        raise ValueError(f"coupling_matrix has {C.shape[1]} columns for {len(ids)} force bound ids")
    cfg = SmootherConfig(
        method=p["method"], T=p["mpc_step"], horizon=p["horizon"], alpha=p["alpha"],
        beta=p["beta"], gamma=p["gamma"], lam=p["lambda_"], force_bound_ids=ids,
        coupling=C if C.shape[0] else None, obstacle_ids=tuple(p["obstacle_ids"]),
        obstacle_radii=tuple(float(r) for r in p["obstacle_radii"]),
        obstacle_sides=tuple(float(s) for s in p["obstacle_sides"]),
        obstacle_formulation=p["obstacle_formulation"],
        radius_rate_weight=p["radius_rate_weight"], margin=p["margin"])
    why = cfg.validate()
    if why:
        raise ValueError(why)
    return cfg


@dataclass
class Events:
    items: list = field(default_factory=list)

    def add(self, text: str):
        self.items.append(text)


class ConstraintSmoother:
    """One instance per run; :meth:`step` at every MPC instant (lockstep or free-running)."""

    def __init__(self, config: SmootherConfig):
        why = config.validate()
        if why:
            raise ValueError(why)
        self.cfg = config
        self.force_preview: ForceLimitPreview | None = None
        self.obstacle_preview: ObstaclePreview | None = None
        self.events: list[str] = []
        self._force = None
        self._obst: dict[str, ObstacleMpc] = {}

    # -- inputs ----------------------------------------------------------------------------
    def set_force_preview(self, p: ForceLimitPreview, now: float | None = None) -> str | None:
        """Keep ``p`` unless it is bad; return the reason when refused."""
        why = self._check_common(p.stamp, p.times, p.values, now)
        if why is None and np.any(p.values < 0):
            why = "negative force limit"
        if why is None:
            missing = [i for i in self.cfg.force_bound_ids if i not in p.ids]
            if missing:
                why = f"force bound ids {missing} missing from the preview (ids {list(p.ids)})"
        if why:
            return f"force_limit_preview refused: {why}; last good preview kept"
        self.force_preview = p
        return None

    def set_obstacle_preview(self, p: ObstaclePreview, now: float | None = None) -> str | None:
        why = self._check_common(p.stamp, p.times, p.positions, now)
        if why is None:
            missing = [i for i in self.cfg.obstacle_ids if i not in p.ids]
            if missing:
                why = f"obstacle ids {missing} missing from the preview (ids {list(p.ids)})"
        if why:
            return f"obstacle_preview refused: {why}; last good preview kept"
        self.obstacle_preview = p
        return None

    def _check_common(self, stamp, times, values, now):
        if len(times) == 0:
            return "empty preview"
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values)) and np.isfinite(stamp)):
            return "NaN or inf"
        if np.any(np.diff(times) <= 0) or times[0] < 0:
            return "time_from_start not increasing from >= 0"
        if now is not None:
            if stamp > now + FUTURE_TOL:
                return f"stamp {stamp:.3f} s is in the far future (now {now:.3f} s)"
            if stamp + times[-1] < now - self.cfg.horizon and len(times) > 1:
                return f"stamp {stamp:.3f} s is in the past (now {now:.3f} s)"
        return None

    # -- one MPC step -------------------------------------------------------------------------
    def step_force(self, t: float) -> SmoothedForceLimits | None:
        p, cfg = self.force_preview, self.cfg
        if p is None:
            return None
        self._note_extension(p.stamp, t, "force_limit_preview")
        if cfg.method == "none":
            now = p.at(t)
            cols = [p.ids.index(i) for i in cfg.force_bound_ids]
            return SmoothedForceLimits(t, cfg.force_bound_ids, [0.0], now[cols][None, :],
                                       np.zeros((1, len(cols))))
        if cfg.method in ALTERNATIVES:
            cols = [p.ids.index(i) for i in cfg.force_bound_ids]
            w = interval_values(p.stamp + p.times, p.values[:, cols], t, cfg.T, cfg.N, np.minimum)
            if self._force is None:
                self._force = [UpperBoundAlternative(cfg.method, cfg.T) for _ in cols]
            vr = np.array([alt.step(w[:, i]) for i, alt in enumerate(self._force)])
            return SmoothedForceLimits(t, cfg.force_bound_ids, [0.0], vr[None, :, 0], vr[None, :, 1])
        if self._force is None:
            self._force = ForceLimitMpc(cfg.force_bound_ids, cfg.N, cfg.T, cfg.gamma, cfg.coupling,
                                        margin=cfg.margin)
        s, rep = self._force.step(p, t)
        self.events.extend(rep.events)
        return s

    def step_obstacles(self, t: float) -> SmoothedObstacles | None:
        p, cfg = self.obstacle_preview, self.cfg
        if p is None:
            return None
        self._note_extension(p.stamp, t, "obstacle_preview")
        ids = cfg.obstacle_ids
        n = len(ids)
        cols = [p.ids.index(i) for i in ids]
        if cfg.method == "none":
            now = p.at(t)[cols]
            z = np.zeros((1, n, 3))
            return SmoothedObstacles(t, ids, [0.0], now[None], z, z)
        tabs = p.stamp + p.times
        if cfg.method in ALTERNATIVES:
            sides = np.asarray(cfg.obstacle_sides, float).reshape(n, 3)
            pos = np.zeros((1, n, 3)); vel = np.zeros((1, n, 3))
            for k, oid in enumerate(ids):
                y = -sides[k] * p.positions[:, cols[k]]                     # upper bound y ≤ -s·c
                w = interval_values(tabs, y, t, cfg.T, cfg.N, np.minimum)
                alts = self._obst.setdefault(oid, [UpperBoundAlternative(cfg.method, cfg.T, ramp_rate=1.0,
                                                                         v_max=1.0, a_max=10.0, j_max=200.0)
                                                   for _ in range(3)])
                for a in range(3):
                    y0, r0 = alts[a].step(w[:, a])
                    pos[0, k, a], vel[0, k, a] = -sides[k, a] * y0, -sides[k, a] * r0
            return SmoothedObstacles(t, ids, [0.0], pos, vel, np.zeros_like(pos))
        outs = []
        for k, oid in enumerate(ids):
            if oid not in self._obst:
                self._obst[oid] = ObstacleMpc(
                    cfg.obstacle_radii[k], cfg.N, cfg.T, cfg.alpha, cfg.beta,
                    cfg.obstacle_sides[3 * k:3 * k + 3], dynamic=cfg.method == "mpc_dynamic",
                    lam=cfg.lam, formulation=cfg.obstacle_formulation,
                    radius_rate_weight=cfg.radius_rate_weight, margin=cfg.margin)
            out = self._obst[oid].step(tabs, p.positions[:, cols[k]], t)
            self.events.extend(out[-1].events)
            outs.append(out)
        times = outs[0][0]
        pos = np.stack([o[1] for o in outs], axis=1)
        vel = np.stack([o[2] for o in outs], axis=1)
        acc = np.stack([o[3] for o in outs], axis=1)
        radii = rr = None
        if cfg.obstacle_formulation == "sphere":
            radii = np.stack([o[4] for o in outs], axis=1)
            rr = np.stack([o[5] for o in outs], axis=1)
        return SmoothedObstacles(t, ids, times, pos, vel, acc, radii, rr)

    def _note_extension(self, stamp, t, what):
        if t > stamp + 1e-9:
            self.events.append(f"{what} stamped {stamp:.3f} s used at {t:.3f} s: its last value "
                               f"is held over the {t - stamp:.3f} s it does not cover")

    def pop_events(self) -> list[str]:
        ev, self.events = self.events, []
        return ev


# -- in-process runs over a full schedule (tests, benchmarks) ------------------------------------
def preview_of(sched_t, sched_v, t: float, horizon: float):
    """ZOH breakpoints of a schedule over [t, t + horizon]: the value at t, then every entry in
    (t, t + horizon] at its exact offset (the sim_bridge's preview, scenario.ScenarioPlayer)."""
    sched_t = np.asarray(sched_t, float)
    k0 = max(int(np.searchsorted(sched_t, t, side="right")) - 1, 0)
    sel = np.flatnonzero((sched_t > t) & (sched_t <= t + horizon))
    times = np.concatenate([[0.0], sched_t[sel] - t])
    vals = np.concatenate([np.asarray(sched_v)[k0:k0 + 1], np.asarray(sched_v)[sel]])
    return times, vals


def run_force(smoother: ConstraintSmoother, ids, sched_t, sched_v, t_end: float):
    """Lockstep run: a preview every T from the schedule (sched_v (K, n)); the outputs."""
    out = []
    T = smoother.cfg.T
    for k in range(int(round(t_end / T))):
        t = round(k * T, 9)
        times, vals = preview_of(sched_t, sched_v, t, smoother.cfg.horizon)
        smoother.set_force_preview(ForceLimitPreview(t, ids, times, vals))
        out.append(smoother.step_force(t))
    return out


def run_obstacles(smoother: ConstraintSmoother, ids, sched_t, sched_c, t_end: float):
    """Lockstep run for obstacles: sched_c (K, n, 3)."""
    out = []
    T = smoother.cfg.T
    for k in range(int(round(t_end / T))):
        t = round(k * T, 9)
        times, vals = preview_of(sched_t, sched_c, t, smoother.cfg.horizon)
        smoother.set_obstacle_preview(ObstaclePreview(t, ids, times, vals))
        out.append(smoother.step_obstacles(t))
    return out
