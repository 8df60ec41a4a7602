"""One fixed-structure OSQP problem: sparsity set once, values updated each tick, warm-started.

``QuadraticPattern`` builds the upper-triangular CSC pattern of a Hessian that is a sum of
weighted Gram terms Fᵀ diag(w) F (weights updated each tick, e.g. the dynamic weights of eq. 20-21)
and constant blocks, and the linear map w -> the values in that pattern, so an update is one
sparse mat-vec and OSQP's ``update(Px=...)`` keeps its symbolic factorisation.

``FixedQp`` wraps ``osqp.OSQP``: the status of every solve is checked (only ``solved`` is a
solution; anything else returns ``ok=False`` and is never used as a plan), and the warm start is
whatever the caller gives (the MPCs pass the previous solution shifted by one step, or an exact
unconstrained optimum).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from smooth_constraint_control.qp_support.osqp_interrupt import raise_if_interrupted

INF = osqp.constant("OSQP_INFTY")
_SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)


class QuadraticPattern:
    """½ zᵀ P z with P = Σ_terms Fᵀ diag(w_group) F (+ constant terms), upper-triangular CSC."""

    def __init__(self, n: int):
        self.n = n
        self._terms = []     # (F coo, offset, group or None, scale)
        self.groups: dict[str, int] = {}

    def add(self, F, offset: int, group: str | None = None, scale: float = 1.0) -> None:
        """Add Fᵀ diag(w) F (w = the weights of ``group``, one per row of F) or, without a group,
        the constant scale·FᵀF, on the variables offset..offset + F.shape[1] - 1."""
        F = sp.coo_matrix(F)
        if group is not None:
            self.groups.setdefault(group, F.shape[0])
            if self.groups[group] != F.shape[0]:
                raise ValueError(f"group {group!r} has {self.groups[group]} weights, F has {F.shape[0]} rows")
        self._terms.append((F, offset, group, float(scale)))

    def build(self) -> None:
        entries = []
        for F, off, group, scale in self._terms:
            Fr = F.tocsr()
            for j in range(Fr.shape[0]):
                cols = Fr.indices[Fr.indptr[j]:Fr.indptr[j + 1]] + off
                vals = Fr.data[Fr.indptr[j]:Fr.indptr[j + 1]]
                c1, c2 = np.meshgrid(cols, cols, indexing="ij")
                v = np.outer(vals, vals) * scale
                keep = c1 <= c2
                entries.append((c1[keep], c2[keep], v[keep], group, j))
        rows = np.concatenate([e[0] for e in entries])
        cols = np.concatenate([e[1] for e in entries])
        pat = sp.csc_matrix((np.ones(len(rows)), (rows, cols)), shape=(self.n, self.n))
        pat.sum_duplicates()
        pat.sort_indices()
        pat.data[:] = 1.0
        self.pattern = pat
        colidx = np.repeat(np.arange(self.n), np.diff(pat.indptr))
        keys = colidx * self.n + pat.indices
        self._const = np.zeros(pat.nnz)
        offsets, total = {}, 0
        for g, m in self.groups.items():
            offsets[g], total = total, total + m
        self.n_weights = total
        self._group_offset = offsets
        mr, mc, mv = [], [], []
        for r, c, v, group, j in entries:
            pos = np.searchsorted(keys, c * self.n + r)
            if group is None:
                np.add.at(self._const, pos, v)
            else:
                mr.append(pos); mc.append(np.full(len(pos), offsets[group] + j)); mv.append(v)
        self._map = (sp.csr_matrix((np.concatenate(mv), (np.concatenate(mr), np.concatenate(mc))),
                                   shape=(pat.nnz, max(total, 1))) if mr
                     else sp.csr_matrix((pat.nnz, max(total, 1))))

    def values(self, weights: dict[str, np.ndarray] | None = None) -> np.ndarray:
        """The pattern's values for the given per-group weights (concatenated in group order)."""
        if not self.groups:
            return self._const.copy()
        w = np.concatenate([np.asarray(weights[g], float).ravel() for g in self.groups])
        return self._map @ w + self._const

    def matrix(self, weights=None) -> sp.csc_matrix:
        P = self.pattern.copy()
        P.data = self.values(weights)
        return P


@dataclass
class QpResult:
    ok: bool
    status: str
    x: np.ndarray | None
    y: np.ndarray | None
    iterations: int


class FixedQp:
    """min ½ zᵀPz + qᵀz s.t. l ≤ Az ≤ u, P's pattern and A fixed; values of q, l, u, P updated."""

    def __init__(self, pattern: QuadraticPattern, A, *, eps: float, max_iter: int,
                 polishing: bool = False, check_termination: int = 5):
        self.pattern = pattern
        self.A = sp.csc_matrix(A)
        self.A.sort_indices()
        self.settings = dict(verbose=False, eps_abs=eps, eps_rel=eps, max_iter=max_iter,
                             polishing=polishing, warm_starting=True, adaptive_rho=True,
                             check_termination=check_termination)
        self._solver = None
        self._Px = None

    @property
    def m(self) -> int:
        return self.A.shape[0]

    @property
    def n(self) -> int:
        return self.A.shape[1]

    def solve(self, q, l, u, weights=None, warm=None) -> QpResult:
        """One solve; ``warm`` = (x, y) or None. l, u may hold ±inf."""
        q = np.asarray(q, float)
        l = np.clip(np.asarray(l, float), -INF, INF)
        u = np.clip(np.asarray(u, float), -INF, INF)
        Px = self.pattern.values(weights)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(Px))
                and not np.any(np.isnan(l)) and not np.any(np.isnan(u))):
            return QpResult(False, "non_finite_input", None, None, 0)
        if self._solver is None:
            P = self.pattern.pattern.copy()
            P.data = Px
            self._solver = osqp.OSQP()
            self._solver.setup(P, q, self.A, l, u, **self.settings)
        elif self._Px is not None and np.array_equal(Px, self._Px):
            self._solver.update(q=q, l=l, u=u)
        else:
            self._solver.update(q=q, l=l, u=u, Px=Px)
        self._Px = Px
        if warm is not None:
            self._solver.warm_start(x=warm[0], y=warm[1])
        res = self._solver.solve(raise_error=False)
        raise_if_interrupted(res.info.status_val)
        it = int(res.info.iter)
        if int(res.info.status_val) != _SOLVED or res.x is None or not np.all(np.isfinite(res.x)):
            return QpResult(False, str(res.info.status), None, None, it)
        return QpResult(True, "solved", res.x.copy(), res.y.copy(), it)
