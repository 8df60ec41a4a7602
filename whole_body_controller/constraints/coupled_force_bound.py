"""Coupled contact force bounds A F ≤ b (the paper's example f1 + f2 ≤ f3, §III.A).

Each row r couples the normal forces of the contacts: Σ_i C[r, i] n_i^T F_c,i ≤ b_r, where b_r is
the smoothed limit of bound id ``bound_ids[r]`` at tick time (or 0 without valid data, the
conservative value). With C = [[1, 1]] and bound "f3" this is f1 + f2 ≤ f̄3. Inactive while not
in contact. Relaxable.
"""

from __future__ import annotations

import numpy as np

from ..qp import QPProblem, QPStructure
from .base import Constraint


class CoupledForceBound(Constraint):
    name = "coupled_force_bound"

    def __init__(self, var, normals: list[np.ndarray], matrix: np.ndarray, bound_ids: list[str]):
        super().__init__(var)
        self.normals = [np.asarray(n, float) / np.linalg.norm(n) for n in normals]
        self.C = np.atleast_2d(np.asarray(matrix, float)).reshape(len(bound_ids), len(normals)) \
            if len(bound_ids) else np.zeros((0, len(normals)))
        self.bound_ids = list(bound_ids)

    def declare(self, structure: QPStructure):
        pat = self._pattern(len(self.bound_ids))
        for r in range(len(self.bound_ids)):
            for i in range(len(self.normals)):
                if self.C[r, i] != 0.0:
                    pat[r, self.var.contact(i)] = True
        return self._declare(structure, pat, self.bound_ids)

    def write(self, state, ctx, pb: QPProblem) -> None:
        A, l, u = self._views(pb)
        if self._constant_pending():
            for r in range(len(self.bound_ids)):
                for i, n in enumerate(self.normals):
                    A[r, self.var.contact(i)] = self.C[r, i] * n
            l[:] = -np.inf
        for r, bid in enumerate(self.bound_ids):
            u[r] = ctx.force_limits.get(bid, 0.0) if ctx.in_contact else np.inf

    @staticmethod
    def kernel(a, par, row):
        """:meth:`write`: u_r = f̄_r in contact (``a.flags[0]``; each bound id's f̄ in
        ``a.coupled_limits``), +inf otherwise."""
        u, limits, inc = a.u, a.coupled_limits, a.flags[0]
        for i in range(limits.shape[0]):
            u[row + i] = limits[i] if inc else np.inf
