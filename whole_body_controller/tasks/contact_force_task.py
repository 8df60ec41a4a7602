"""Contact force tracking (paper §II.A): T(χ) = F_c - F_c^ref, cost w ‖T‖².

F_c^ref = F_ref n for each contact in contact (the force ON the robot, world frame, n the outward
surface normal), so n^T F_c → F_ref and the tangential force → 0. Without contact the term is not
added (F_c is then fixed to 0 by the rigid-contact rows).
"""

from __future__ import annotations

import numpy as np

from ..qp import QPProblem, QPStructure
from .base import Task


class ContactForceTask(Task):
    name = "contact_force_task"

    def __init__(self, var, normals: list[np.ndarray]):
        super().__init__(var)
        self.normals = [np.asarray(n, float) / np.linalg.norm(n) for n in normals]
        self.f_ref, self.weight = 0.0, 0.0

    def configure(self, cfg) -> None:
        self.f_ref, self.weight = cfg.force_reference, cfg.weight_force

    def declare(self, structure: QPStructure) -> None:
        structure.add_cost_pattern(self.var.force, dense=False)

    def numbers(self, state) -> np.ndarray:
        """[w, F_ref, the force columns' start, n_i (3 each)]."""
        return np.concatenate([[self.weight, self.f_ref, self.var.force.start],
                               np.ravel(self.normals)])

    @staticmethod
    def kernel(a, par, row):
        """:meth:`add` (in contact only, ``a.flags[0]``): P_cc += w, q_c -= w F_ref n_i,k."""
        w = par[0]
        if a.flags[0] and w > 0.0:
            P, f, c0 = a.P, a.f, int(par[2])
            wf = w * par[1]
            for i in range((par.shape[0] - 3) // 3):
                for k in range(3):
                    c = c0 + 3 * i + k
                    P[c, c] += w
                    f[c] -= wf * par[3 + 3 * i + k]

    def add(self, state, ctx, pb: QPProblem) -> None:
        if not ctx.in_contact or self.weight <= 0.0:
            return
        diag, q = self._views(pb)
        for i, n in enumerate(self.normals):
            s = self.var.contact(i)
            diag[s] += self.weight
            q[s] -= self.weight * self.f_ref * n
