"""Joint velocity limits (eq. 4) with the constraint time step δt_c > dt (§III.C).

    -q̇_max ≤ q̇_k + q̈_k δt_c ≤ q̇_max

An active row gives a first-order approach Ḋ = -D/δt_c to the limit (no overshoot). Relaxable.
"""

from __future__ import annotations

import numpy as np

from ..qp import QPProblem, QPStructure
from .base import Constraint


class JointVelocityLimit(Constraint):
    name = "joint_velocity_limit"

    def __init__(self, var, qd_max, joint_names: list[str]):
        super().__init__(var)
        self._eye = np.eye(var.nv)
        self.qd_max = np.asarray(qd_max, float)
        self.dt_c = 0.0
        self.joint_names = list(joint_names)

    def configure(self, cfg) -> None:
        self.dt_c = cfg.joint_limit_dt

    def declare(self, structure: QPStructure):
        nv = self.var.nv
        pat = self._pattern(nv)
        pat[np.arange(nv), self.var.qdd.start + np.arange(nv)] = True
        self.block = structure.add_rows(self.name, pat, self.relaxable,
                                        [f"{self.name}[{j}]" for j in self.joint_names])
        return self.block

    def write(self, state, ctx, pb: QPProblem) -> None:
        A, l, u = self._views(pb)
        # the row divided by δt_c (same constraint, unit-scale row)
        if self._constant_pending():
            A[:, self.var.qdd] = self._eye
            self._neg_qd_max = -self.qd_max
        np.subtract(self._neg_qd_max, state.qd, out=l)
        l /= self.dt_c
        np.subtract(self.qd_max, state.qd, out=u)
        u /= self.dt_c
