"""Torque limits (eq. 6): τ_min ≤ τ_k ≤ τ_max (URDF effort limits, symmetric). Never relaxed."""

from __future__ import annotations

import numpy as np

from ..qp import QPProblem, QPStructure
from .base import Constraint


class TorqueLimit(Constraint):
    name = "torque_limit"
    relaxable = False

    def __init__(self, var, tau_max, joint_names: list[str]):
        super().__init__(var)
        self._eye = np.eye(var.nv)
        self.tau_max = np.asarray(tau_max, float)
        self.joint_names = list(joint_names)

    def declare(self, structure: QPStructure):
        nv = self.var.nv
        pat = self._pattern(nv)
        pat[np.arange(nv), self.var.tau.start + np.arange(nv)] = True
        self.block = structure.add_rows(self.name, pat, self.relaxable,
                                        [f"{self.name}[{j}]" for j in self.joint_names])
        return self.block

    def write(self, state, ctx, pb: QPProblem) -> None:
        A, l, u = self._views(pb)
        if self._constant_pending():  # nothing here depends on the state: written once
            A[:, self.var.tau] = self._eye
        np.negative(self.tau_max, out=l)
        np.copyto(u, self.tau_max)
