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

    def add(self, state, ctx, pb: QPProblem) -> None:
        if self.weight <= 0.0:
            return
        if self.q_ref is None:
            self.q_ref = state.q.copy()
        diag, q = self._views(pb)
        cmd = self.kp * (self.q_ref - state.q) - self.kd * state.qd
        s = self.var.qdd
        diag[s] += self.weight
        q[s] -= self.weight * cmd
