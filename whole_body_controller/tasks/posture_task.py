"""Posture: a joint-space PD target for the redundancy (null space of the frame task).

T(χ) = q̈ - q̈^cmd,  q̈^cmd = K_p (q^ref - q) - K_d q̇, cost w ‖T‖² (same PD form as §II.A in
joint space); q^ref is the first configuration the controller received unless given.
"""

from __future__ import annotations

import numpy as np

from ..qp import QPProblem, QPStructure
from .base import Task


class PostureTask(Task):
    name = "posture_task"

    def __init__(self, var, q_ref: np.ndarray | None = None):
        super().__init__(var)
        self.kp = self.kd = self.weight = 0.0
        self.q_ref = None if q_ref is None else np.array(q_ref, dtype=float)

    def configure(self, cfg) -> None:
        self.kp, self.kd, self.weight = cfg.posture_kp, cfg.posture_kd, cfg.posture_weight

    def declare(self, structure: QPStructure) -> None:
        structure.add_cost_pattern(self.var.qdd, dense=False)

    def target(self, state):
        """q^ref: the first configuration it sees while weighted (None before)."""
        if self.q_ref is None and self.weight > 0.0:
            self.q_ref = state.q.copy()
        return self.q_ref

    def numbers_key(self, state) -> tuple:
        """What the numbers depend on besides the config (the compiled build packs them again
        when it is another object): q^ref."""
        return (self.target(state),)

    def numbers(self, state) -> np.ndarray:
        """[K_p, K_d, w, the q̈ columns' start, q^ref (0 before it is set)]."""
        q_ref = np.zeros(self.var.nv) if self.q_ref is None else self.q_ref
        return np.concatenate([[self.kp, self.kd, self.weight, self.var.qdd.start], q_ref])

    @staticmethod
    def kernel(a, par, row):
        """:meth:`add`: P_jj += w, q_j -= w (K_p (q^ref_j - q_j) - K_d q̇_j)."""
        w = par[2]
        if w > 0.0:
            P, f, q, qd, c0 = a.P, a.f, a.q, a.qd, int(par[3])
            for j in range(q.shape[0]):
                cmd = par[0] * (par[4 + j] - q[j]) - par[1] * qd[j]
                P[c0 + j, c0 + j] += w
                f[c0 + j] -= w * cmd

    def add(self, state, ctx, pb: QPProblem) -> None:
        if self.weight <= 0.0:
            return
        self.target(state)
        diag, q = self._views(pb)
        cmd = self.kp * (self.q_ref - state.q) - self.kd * state.qd
        s = self.var.qdd
        diag[s] += self.weight
        q[s] -= self.weight * cmd
