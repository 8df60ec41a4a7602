"""Equation of motion (eq. 1-2) as equality rows of the QP.

    M(q) q̈ + n(q, q̇) = τ + J_c(q)^T F_c      <=>      [M  -I  -J_c^T] χ = -n        (eq. 2, A χ = b)

with J_c the stacked linear (point) Jacobians of the contact frames (LOCAL_WORLD_ALIGNED, so
F_c is the force on the robot in world coordinates), M and n = h from Pinocchio (crba,
nonLinearEffects). Never relaxed.
"""

from __future__ import annotations

import numpy as np

from ..qp import QPProblem, QPStructure
from .base import Constraint


class EquationOfMotion(Constraint):
    name = "equation_of_motion"
    relaxable = False

    def __init__(self, var, contact_frames: list[str]):
        super().__init__(var)
        self._minus_eye = -np.eye(var.nv)
        self.contact_frames = list(contact_frames)

    def declare(self, structure: QPStructure):
        nv = self.var.nv
        pat = self._pattern(nv)
        pat[:, self.var.qdd] = True
        pat[np.arange(nv), self.var.tau.start + np.arange(nv)] = True
        pat[:, self.var.force] = True
        self.block = structure.add_rows(self.name, pat, self.relaxable,
                                        [f"{self.name}[{i}]" for i in range(nv)])
        return self.block

    def _bind(self, A):
        self._A_qdd = A[:, self.var.qdd]
        self._A_contact = [A[:, self.var.contact(i)] for i in range(len(self.contact_frames))]

    def write(self, state, ctx, pb: QPProblem) -> None:
        A, l, u = self._views(pb)
        if self._constant_pending():
            A[:, self.var.tau] = self._minus_eye
        np.copyto(self._A_qdd, state.M)
        for f, Ac in zip(self.contact_frames, self._A_contact):
            np.negative(state.frames[f].jacobian[:3].T, out=Ac)
        np.negative(state.h, out=l)
        np.copyto(u, l)

    def numbers(self, state) -> np.ndarray:
        """[the q̈ columns' start, the force columns' start, each contact frame's index]."""
        return np.array([self.var.qdd.start, self.var.force.start,
                         *(state.frame_names.index(f) for f in self.contact_frames)], float)

    @staticmethod
    def kernel(a, par, row):
        """:meth:`write`: the rows [M, ·, -J_c^T] and l = u = -h."""
        A, l, u, M, h, Jf = a.A, a.l, a.u, a.M, a.h, a.Jf
        nv, c0, cf = M.shape[0], int(par[0]), int(par[1])
        for i in range(nv):
            for c in range(nv):
                A[row + i, c0 + c] = M[i, c]
            for k in range(par.shape[0] - 2):
                J = Jf[int(par[2 + k])]
                for j in range(3):
                    A[row + i, cf + 3 * k + j] = -J[j, i]
            l[row + i] = -h[i]
            u[row + i] = l[row + i]
