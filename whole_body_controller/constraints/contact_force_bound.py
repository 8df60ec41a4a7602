"""Contact force bounds (eq. 9, smoothed: eq. 12):  0 ≤ f_n = n^T F_c ≤ f̄.

f̄ is the smoothed force limit of the contact's bound id evaluated at the controller's own tick
time (``SmoothedForceLimits.at(t)``: f̄_k + ḟ_k (t - t_k), eq. 13), never a sample held for 10 ms;
without valid data the bound is the conservative 0 (see ``bound_inputs``). A row is inactive while
not in contact (F_c is then 0 by the rigid-contact rows). Relaxable (fallback 1).
"""

from __future__ import annotations

import numpy as np

from ..qp import QPProblem, QPStructure
from .base import Constraint


class ContactForceBound(Constraint):
    name = "contact_force_bound"

    def __init__(self, var, frames: list[str], normals: list[np.ndarray], bound_ids: list[str]):
        super().__init__(var)
        self.frames = list(frames)
        self.normals = [np.asarray(n, float) / np.linalg.norm(n) for n in normals]
        self.bound_ids = list(bound_ids)

    def declare(self, structure: QPStructure):
        pat = self._pattern(len(self.frames))
        for i in range(len(self.frames)):
            pat[i, self.var.contact(i)] = True
        return self._declare(structure, pat, self.bound_ids)

    def write(self, state, ctx, pb: QPProblem) -> None:
        A, l, u = self._views(pb)
        if self._constant_pending():
            for i, n in enumerate(self.normals):
                A[i, self.var.contact(i)] = n
        for i, bid in enumerate(self.bound_ids):
            if ctx.in_contact:
                l[i] = 0.0
                u[i] = max(ctx.force_limits.get(bid, 0.0), 0.0)
            else:
                l[i], u[i] = -np.inf, np.inf

    @staticmethod
    def kernel(a, par, row):
        """:meth:`write`: 0 ≤ f_n ≤ max(f̄, 0) in contact (``a.flags[0]``; f̄ of each bound id
        in ``a.limits``), free otherwise."""
        l, u, limits, inc = a.l, a.u, a.limits, a.flags[0]
        for i in range(limits.shape[0]):
            r = row + i
            l[r] = 0.0 if inc else -np.inf
            u[r] = max(limits[i], 0.0) if inc else np.inf
