"""Rigid contact: no acceleration of the contact point along the constrained directions.

For each contact i with basis B_i = [n_i, t_i1, t_i2] (n the surface normal, world frame):

    B_i,k (J_c,i q̈ + J̇_c,i q̇) = 0        for the constrained directions k (while in contact)
    B_i,k F_c,i = 0                      for the free directions (frictionless model) and for
                                         every direction when not in contact (no force without
                                         contact, §II.B.3).

``directions="normal"`` constrains only n (a frictionless point contact: the tangential position
is held by the frame task); ``"all"`` constrains the three directions (a sticking contact; no
friction cone is imposed). Equality rows, never relaxed. J̇_c q̇ is Pinocchio's classical frame
acceleration with q̈ = 0.
"""

from __future__ import annotations

import numpy as np

from smooth_constraint_control.qp_support import fixed_order as fo

from ..qp import QPProblem, QPStructure
from .base import Constraint


def contact_basis(normal: np.ndarray) -> np.ndarray:
    """Rows [n; t1; t2], an orthonormal basis with n first."""
    n = np.asarray(normal, float) / fo.norm(normal)
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = np.cross(n, a)
    t1 /= fo.norm(t1)
    return np.vstack([n, t1, np.cross(n, t1)])


class RigidContact(Constraint):
    name = "rigid_contact"
    relaxable = False

    def __init__(self, var, frames: list[str], normals: list[np.ndarray], directions: str = "normal"):
        super().__init__(var)
        if directions not in ("normal", "all"):
            raise ValueError(f"rigid_contact: directions must be 'normal' or 'all', not {directions!r}")
        self.frames = list(frames)
        self.bases = [contact_basis(n) for n in normals]
        self.constrained = np.array([True, directions == "all", directions == "all"])

    def declare(self, structure: QPStructure):
        nc = len(self.frames)
        pat = self._pattern(6 * nc)
        labels = []
        for i, f in enumerate(self.frames):
            pat[6 * i:6 * i + 3, self.var.qdd] = True
            pat[6 * i + 3:6 * i + 6, self.var.contact(i)] = True
            labels += [f"{self.name}[{f}:acc_{k}]" for k in "ntt"] + \
                      [f"{self.name}[{f}:force_{k}]" for k in "ntt"]
        self.block = structure.add_rows(self.name, pat, self.relaxable, labels)
        return self.block

    def _bind(self, A):
        self._A_acc = [A[6 * i:6 * i + 3, self.var.qdd] for i in range(len(self.frames))]
        self._neg_bases = [-B for B in self.bases]

    def write(self, state, ctx, pb: QPProblem) -> None:
        A, l, u = self._views(pb)
        in_contact = bool(ctx.in_contact)
        on = self.constrained & in_contact
        if self._constant_pending(in_contact):
            # what depends only on the mode: the free rows' bounds, the force rows
            for i, B in enumerate(self.bases):
                r = slice(6 * i, 6 * i + 3)
                rf = slice(6 * i + 3, 6 * i + 6)
                if on.any():
                    l[r] = np.where(on, 0.0, -np.inf)
                    u[r] = np.where(on, 0.0, np.inf)
                else:  # no contact: acceleration rows free, F_c = 0
                    self._A_acc[i][:] = 0.0
                    l[r], u[r] = -np.inf, np.inf
                A[rf, self.var.contact(i)] = B
                l[rf] = np.where(on, -np.inf, 0.0)
                u[rf] = np.where(on, np.inf, 0.0)
            self._rows_on = np.flatnonzero(on)
        if not on.any():
            return
        for i, (f, B) in enumerate(zip(self.frames, self.bases)):
            fs = state.frames[f]
            fo.matmul(B, fs.jacobian[:3], out=self._A_acc[i])
            rhs = fo.matmul(self._neg_bases[i], fs.bias_acceleration[:3])
            rows = 6 * i + self._rows_on
            l[rows] = u[rows] = rhs[self._rows_on]

    def numbers(self, state) -> np.ndarray:
        """[the q̈ columns' start, the three directions constrained (1/0), then per contact its
        frame's index and its basis B (9, row-major)]."""
        per = [[state.frame_names.index(f), *np.ravel(B)] for f, B in zip(self.frames, self.bases)]
        return np.concatenate([[self.var.qdd.start], self.constrained.astype(float), *per])

    @staticmethod
    def kernel(a, par, row):
        """:meth:`write` in contact (``a.flags[0]``) with a direction constrained: the rows
        B_k J_c and l = u = -B_k J̇_c q̇ of the constrained directions (6 rows per contact:
        the 3 acceleration rows, then the 3 force rows, constant)."""
        if not (a.flags[0] and (par[1] or par[2] or par[3])):
            return
        A, l, u, Jf, Af = a.A, a.l, a.u, a.Jf, a.Af
        c0, nv = int(par[0]), a.M.shape[0]
        for k in range((par.shape[0] - 4) // 10):
            p = 4 + 10 * k
            fi = int(par[p])
            J, acc = Jf[fi], Af[fi]
            for r in range(3):
                rw = row + 6 * k + r
                b0, b1, b2 = par[p + 1 + 3 * r], par[p + 2 + 3 * r], par[p + 3 + 3 * r]
                for c in range(nv):
                    A[rw, c0 + c] = b0 * J[0, c] + b1 * J[1, c] + b2 * J[2, c]
                if par[1 + r]:
                    rhs = -b0 * acc[0] + -b1 * acc[1] + -b2 * acc[2]
                    l[rw] = rhs
                    u[rw] = rhs
