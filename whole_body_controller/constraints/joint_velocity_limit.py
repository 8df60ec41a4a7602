"""Joint velocity limits (eq. 4) with the constraint time step δt_c > dt (§III.C).

    -q̇_max ≤ q̇_k + q̈_k δt_c ≤ q̇_max

An active row gives a first-order approach Ḋ = -D/δt_c to the limit (no overshoot). Relaxable.
"""

from __future__ import annotations

import numpy as np

from ..qp import QPProblem
from .base import JointRows


class JointVelocityLimit(JointRows):
    name = "joint_velocity_limit"

    def __init__(self, var, qd_max, joint_names: list[str]):
        super().__init__(var, joint_names)
        self.qd_max = np.asarray(qd_max, float)
        self.dt_c = 0.0

    def configure(self, cfg) -> None:
        self.dt_c = cfg.joint_limit_dt

    def write(self, state, ctx, pb: QPProblem) -> None:
        A, l, u = self._views(pb)
        # the row divided by δt_c (same constraint, unit-scale row)
        if self._constant_pending():
            self._write_unit_rows(A)
            self._neg_qd_max = -self.qd_max
        np.subtract(self._neg_qd_max, state.qd, out=l)
        l /= self.dt_c
        np.subtract(self.qd_max, state.qd, out=u)
        u /= self.dt_c

    def numbers(self, state) -> np.ndarray:
        """[δt_c, q̇_max (nv), -q̇_max (nv)]."""
        return np.concatenate([[self.dt_c], self.qd_max, -self.qd_max])

    @staticmethod
    def kernel(a, par, row):
        """:meth:`write`: (∓q̇_max - q̇) / δt_c."""
        l, u, qd = a.l, a.u, a.qd
        nv = qd.shape[0]
        dv = par[0]
        for j in range(nv):
            l[row + j] = (par[1 + nv + j] - qd[j]) / dv
            u[row + j] = (par[1 + j] - qd[j]) / dv
