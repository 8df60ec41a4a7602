"""Torque limits (eq. 6): τ_min ≤ τ_k ≤ τ_max (URDF effort limits, symmetric). Never relaxed."""

from __future__ import annotations

import numpy as np

from ..qp import QPProblem
from .base import JointRows


class TorqueLimit(JointRows):
    name = "torque_limit"
    relaxable = False
    column = "tau"

    def __init__(self, var, tau_max, joint_names: list[str]):
        super().__init__(var, joint_names)
        self.tau_max = np.asarray(tau_max, float)

    def write(self, state, ctx, pb: QPProblem) -> None:
        A, l, u = self._views(pb)
        if self._constant_pending():  # nothing here depends on the state: written once
            self._write_unit_rows(A)
        np.negative(self.tau_max, out=l)
        np.copyto(u, self.tau_max)
