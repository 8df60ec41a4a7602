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

    def add(self, state, ctx, pb: QPProblem) -> None:
        if not ctx.in_contact or self.weight <= 0.0:
            return
        diag, q = self._views(pb)
        for i, n in enumerate(self.normals):
            s = self.var.contact(i)
            diag[s] += self.weight
            q[s] -= self.weight * self.f_ref * n
