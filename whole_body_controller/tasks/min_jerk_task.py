"""The baseline's min-jerk term (paper §IV.A): W ‖q̈ - q̈_prev‖².

The paper writes the term as ‖q̈‖²_W but names it a *min-jerk* term meant to limit the changes of
joint torques; a penalty on q̈ itself does not do that. The jerk is (q̈ - q̈_prev)/dt with q̈_prev the
previous tick's solution, so W ‖q̈ - q̈_prev‖² is the jerk penalty W dt² ‖jerk‖² (DESIGN.md).
Paper values for the force experiment: W = 1e-3, Q = I, R = 1e-6.
"""

from __future__ import annotations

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

    def add(self, state, ctx, pb: QPProblem) -> None:
        if self.weight <= 0.0 or ctx.qdd_prev is None:
            return
        diag, q = self._views(pb)
        s = self.var.qdd
        diag[s] += self.weight
        q[s] -= self.weight * ctx.qdd_prev
