"""Regularisation of the action variable, the ‖χ‖²_R term of eq. 10.

R = diag(r_qdd I, r_tau I, r_force I) (the paper uses one scalar R, e.g. 1e-6 in §IV.A). It also
makes the QP strictly convex, so the solution is unique (§II.C).
"""

from __future__ import annotations

import numpy as np

from ..qp import QPProblem, QPStructure
from .base import Task


class Regularization(Task):
    name = "regularization"

    def __init__(self, var, r_qdd: float = 0.0, r_tau: float = 0.0, r_force: float = 0.0):
        super().__init__(var)
        self.r = (r_qdd, r_tau, r_force)

    def configure(self, cfg) -> None:
        """The paper's one scalar R on every part of χ."""
        self.r = (cfg.regularization,) * 3

    def declare(self, structure: QPStructure) -> None:
        structure.add_cost_pattern(slice(0, self.var.n), dense=False)

    @property
    def r(self) -> tuple[float, float, float]:
        return self._r

    @r.setter
    def r(self, values) -> None:
        v = self.var
        self._r = tuple(float(x) for x in values)
        self._diag = np.concatenate([np.full(v.nv, self._r[0]), np.full(v.nv, self._r[1]),
                                     np.full(v.nf, self._r[2])])
        self._idx = np.arange(v.n)

    def numbers(self, state) -> np.ndarray:
        """R's diagonal over χ."""
        return self._diag.copy()

    @staticmethod
    def kernel(a, par, row):
        """:meth:`add`: P_jj += R_jj."""
        P = a.P
        for j in range(par.shape[0]):
            P[j, j] += par[j]

    def add(self, state, ctx, pb: QPProblem) -> None:
        diag, _ = self._views(pb)
        diag += self._diag
