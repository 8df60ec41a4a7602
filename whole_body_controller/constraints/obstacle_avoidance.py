"""Obstacle avoidance (eq. 7-8) against the smoothed obstacle, with the constraint step δt_c.

For every movable robot collision primitive (one row each, so the closest pair can change without
a row appearing or vanishing) and every sphere obstacle of centre c and radius r̄:

    d_k + (n^T(J_p q̇ - ċ) - ṙ) δt_c + δt_c²/2 n^T(J_p q̈ + J̇_p q̇ - c̈) ≥ d_safe          (eq. 8)

with d = ‖p - c‖ - r̄ (Pinocchio/coal distance from the primitive to the centre, minus the radius),
n the unit normal from the obstacle to the robot witness point p, J_p its point Jacobian (see
``robot_state``). c, ċ, c̈ are the smoothed obstacle state and r̄, ṙ the smoothed radius, evaluated at
the controller's own tick time (``SmoothedObstacles.at`` / ``radius_at``); with the raw radius,
ṙ = 0. An active row acts on d as a damped spring (ζ = 1/√2, §III.C), whose overshoot (≤ 4.3 % of
|ḋ| δt_c) the safety distance d_safe covers. A pair with no obstacle data is inactive. Relaxable.
"""

from __future__ import annotations

import numpy as np

from smooth_constraint_control.qp_support import fixed_order as fo

from ..qp import QPProblem, QPStructure
from .base import Constraint


class ObstacleAvoidance(Constraint):
    name = "obstacle_avoidance"

    def __init__(self, var, obstacle_ids: list[str], pair_names: list[str]):
        super().__init__(var)
        self.obstacle_ids = list(obstacle_ids)
        self.pair_names = list(pair_names)
        self.dt_c = self.safety_distance = 0.0
        self.last_distance: dict[str, np.ndarray] = {}  # signed d per pair, this tick

    def configure(self, cfg) -> None:
        self.dt_c, self.safety_distance = cfg.obstacle_dt, cfg.safety_distance

    def declare(self, structure: QPStructure):
        P = len(self.pair_names)
        pat = self._pattern(P * len(self.obstacle_ids))
        pat[:, self.var.qdd] = True
        labels = [f"{self.name}[{o}:{g}]" for o in self.obstacle_ids for g in self.pair_names]
        self.block = structure.add_rows(self.name, pat, self.relaxable, labels)
        return self.block

    def _bind(self, A):
        P = len(self.pair_names)
        self._A_obs = [A[k * P:(k + 1) * P, self.var.qdd] for k in range(len(self.obstacle_ids))]

    def write(self, state, ctx, pb: QPProblem) -> None:
        A, l, u = self._views(pb)
        P = len(self.pair_names)
        dt = self.dt_c
        if self._constant_pending():
            u[:] = np.inf
        for k, oid in enumerate(self.obstacle_ids):
            r = slice(k * P, (k + 1) * P)
            obs = ctx.obstacles.get(oid)
            dist = state.obstacles.get(oid)
            if obs is None or dist is None:
                self._A_obs[k][:] = 0.0
                l[r] = -np.inf
                self.last_distance.pop(oid, None)
                continue
            d = dist.distance - obs.radius
            self.last_distance[oid] = d
            d_dot = dist.velocity - fo.matmul(dist.normal, obs.velocity) - obs.radius_rate
            bias = dist.bias - fo.matmul(dist.normal, obs.acceleration)
            # eq. 8 divided by δt_c²/2 (same constraint; rows in m/s² are well scaled for OSQP)
            np.copyto(self._A_obs[k], dist.jacobian)
            with np.errstate(invalid="ignore"):
                lo = (self.safety_distance - d - d_dot * dt) * (2.0 / (dt * dt)) - bias
            l[r] = np.where(dist.active, lo, -np.inf)

    def numbers(self, state) -> np.ndarray:
        """[δt_c, d_safe, the q̈ columns' start]."""
        return np.array([self.dt_c, self.safety_distance, self.var.qdd.start], float)

    @staticmethod
    def kernel(a, par, row):
        """:meth:`write` for every obstacle of the state's table ``a.obs`` (columns: centre,
        velocity, acceleration, radius, radius rate; ``a.present`` flags the given ones) and
        every pair: A = n^T J_p, l = (d_safe - d - ḋ δt_c) 2/δt_c² - (n^T J̇_p q̇ - n^T c̈) on
        the active pairs, -inf elsewhere; ``a.dsig`` = d per pair, ``a.dmin`` its minimum."""
        A, l, obs, present = a.A, a.l, a.obs, a.present
        dist, normal, jac, vel, bias, active = a.dist, a.normal, a.jac, a.vel, a.bias, a.active
        dmin, dsig = a.dmin, a.dsig
        nv, P = jac.shape[2], dist.shape[1]
        dt, d_safe, c0 = par[0], par[1], int(par[2])
        k2 = 2.0 / (dt * dt)
        for o in range(obs.shape[0]):
            r0 = row + o * P
            if not present[o]:
                for p in range(P):
                    for c in range(nv):
                        A[r0 + p, c0 + c] = 0.0
                    l[r0 + p] = -np.inf
                continue
            m = np.inf
            for p in range(P):
                n = normal[o, p]
                d = dist[o, p] - obs[o, 9]
                dsig[o, p] = d
                m = min(m, d)
                nc = n[0] * obs[o, 3] + n[1] * obs[o, 4] + n[2] * obs[o, 5]
                na = n[0] * obs[o, 6] + n[1] * obs[o, 7] + n[2] * obs[o, 8]
                d_dot = vel[o, p] - nc - obs[o, 10]
                for c in range(nv):
                    A[r0 + p, c0 + c] = jac[o, p, c]
                lo = (d_safe - d - d_dot * dt) * k2 - (bias[o, p] - na)
                l[r0 + p] = lo if active[o, p] else -np.inf
            dmin[o] = m
