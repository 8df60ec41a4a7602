"""The baseline's min-jerk term (paper §IV.A): W ‖q̈ - q̈_prev‖².

The paper writes the term as ‖q̈‖²_W but names it a *min-jerk* term meant to limit the changes of
joint torques; a penalty on q̈ itself does not do that. The jerk is (q̈ - q̈_prev)/dt with q̈_prev the
previous tick's solution, so W ‖q̈ - q̈_prev‖² is the jerk penalty W dt² ‖jerk‖² (DESIGN.md).
Paper values for the force experiment: W = 1e-3, Q = I, R = 1e-6.
"""

from __future__ import annotations

import numpy as np

from ..qp import QPProblem, QPStructure
from .base import Task


class MinJerkTask(Task):
    name = "min_jerk_task"

    def __init__(self, var):
        super().__init__(var)
        self.weight = 0.0

    def configure(self, cfg) -> None:
        self.weight = cfg.min_jerk_weight

    def declare(self, structure: QPStructure) -> None:
        structure.add_cost_pattern(self.var.qdd, dense=False)

    def numbers(self, state) -> np.ndarray:
        """[W, the q̈ columns' start]."""
        return np.array([self.weight, self.var.qdd.start], float)

    @staticmethod
    def kernel(a, par, row):
        """:meth:`add` (once there is a q̈_prev, ``a.flags[1]``): P_jj += W, q_j -= W q̈_prev,j."""
        w = par[0]
        if w > 0.0 and a.flags[1]:
            P, f, qdd_prev, c0 = a.P, a.f, a.qdd_prev, int(par[1])
            for j in range(qdd_prev.shape[0]):
                P[c0 + j, c0 + j] += w
                f[c0 + j] -= w * qdd_prev[j]

    def add(self, state, ctx, pb: QPProblem) -> None:
        if self.weight <= 0.0 or ctx.qdd_prev is None:
            return
        diag, q = self._views(pb)
        s = self.var.qdd
        diag[s] += self.weight
        q[s] -= self.weight * ctx.qdd_prev
