"""The torque QP of eq. 10 as a value, with a fixed structure (the solvers: :mod:`.osqp_solver`,
:mod:`.daqp_solver`).

    χ* = argmin_χ ½ χ^T P χ + q^T χ     s.t.   l ≤ A χ ≤ u,        χ = [q̈, τ, F_c]

(the paper's ‖T(χ)‖²_Q + ‖χ‖²_R with A χ = b as rows with l = u and G χ ≤ h as rows with
l = -inf). :class:`QPProblem` is the value (dense arrays you can print, save with :meth:`save`,
or hand to a test); :class:`QPStructure` gives every constraint a fixed slice of rows and a fixed
sparsity pattern at set-up, so each tick the pieces only write values into their slice and a
solver set up once updates its values (warm-started from the previous solution).

Relaxation (fallback 1): a solve with ``relaxed=True`` answers the QP with one slack per
*relaxable* row, l ≤ A χ + s ≤ u, and the cost ½ Σ_i w_i s_i², so an infeasible set of relaxable
rows (joint limits, obstacles, force bounds) still has a solution that violates them as little as
possible. Each row's weight is w_s / (a_iᵀ P⁻¹ a_i) (:func:`slack_weights`, w_s = ``slack_weight``):
the violation is measured in the row's own metric, so that rows in different units (joint
accelerations, the obstacle rows' δt_c-scaled distances) and scaled differently weigh alike.
That is exactly DAQP's soft constraints (it normalises every row by ‖a_i‖_{P⁻¹} and adds
1/w_s to the dual's diagonal), which solve it on the hard QP's own rows and variables, tens of µs
where the lifted problem over [χ, s] (:func:`relaxed_problem`, OSQP's form) costs ms once tens of
obstacles make hundreds of rows. Equality rows (equation of motion, rigid contact) and the torque
limits are never relaxed. Only an optimal solve is accepted (an inaccurate or failed solve is
never fed forward).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from smooth_constraint_control.qp_support import fixed_order as fo

INF = np.inf


@dataclass(frozen=True)
class Variables:
    """Layout of χ = [q̈ (nv), τ (nv), F_c (3 per contact, world frame)]."""

    nv: int
    n_contacts: int

    @property
    def nf(self) -> int:
        return 3 * self.n_contacts

    @property
    def n(self) -> int:
        return 2 * self.nv + self.nf

    @property
    def qdd(self) -> slice:
        return slice(0, self.nv)

    @property
    def tau(self) -> slice:
        return slice(self.nv, 2 * self.nv)

    @property
    def force(self) -> slice:
        return slice(2 * self.nv, self.n)

    def contact(self, i: int) -> slice:
        s = 2 * self.nv + 3 * i
        return slice(s, s + 3)


@dataclass
class RowBlock:
    """A constraint's fixed slice of rows and the columns it may touch."""

    name: str
    rows: slice
    pattern: np.ndarray     # (nrows, n) bool
    relaxable: bool
    labels: list[str]


class QPStructure:
    """Rows and sparsity fixed at set-up; each constraint reserves its block once."""

    def __init__(self, variables: Variables):
        self.var = variables
        self.blocks: list[RowBlock] = []
        self.m = 0
        self._frozen = False
        self.cost_pattern = np.zeros((variables.n, variables.n), dtype=bool)

    def add_rows(self, name: str, pattern: np.ndarray, relaxable: bool,
                 labels: list[str] | None = None) -> RowBlock:
        assert not self._frozen, "structure already frozen"
        pattern = np.asarray(pattern, dtype=bool)
        nrows = pattern.shape[0]
        assert pattern.shape == (nrows, self.var.n), (name, pattern.shape)
        labels = labels if labels is not None else [f"{name}[{i}]" for i in range(nrows)]
        block = RowBlock(name, slice(self.m, self.m + nrows), pattern, relaxable, labels)
        self.blocks.append(block)
        self.m += nrows
        return block

    def add_cost_pattern(self, cols: slice | np.ndarray, dense: bool = True) -> None:
        """Declare the Hessian entries a task writes (a dense block over ``cols``, or its diagonal)."""
        idx = np.arange(self.var.n)[cols]
        if dense:
            self.cost_pattern[np.ix_(idx, idx)] = True
        else:
            self.cost_pattern[idx, idx] = True

    def freeze(self) -> None:
        self._frozen = True
        self.cost_pattern[np.diag_indices(self.var.n)] = True
        self.A_pattern = np.vstack([b.pattern for b in self.blocks]) if self.blocks else \
            np.zeros((0, self.var.n), dtype=bool)
        self.relaxable = np.concatenate(
            [np.full(b.rows.stop - b.rows.start, b.relaxable) for b in self.blocks]) \
            if self.blocks else np.zeros(0, dtype=bool)
        self.labels = [lab for b in self.blocks for lab in b.labels]

    def new_problem(self) -> "QPProblem":
        """A zero problem whose P, q, A live in one flat buffer and l, u in one (2, m) buffer, so
        the solver gathers every OSQP value with one ``np.take`` and clips both bounds at once."""
        n, m = self.var.n, self.m
        flat = np.zeros(n * n + n + m * n)
        lu = np.empty((2, m))
        lu[0], lu[1] = -INF, INF
        return QPProblem(P=flat[:n * n].reshape(n, n), q=flat[n * n:n * n + n],
                         A=flat[n * n + n:].reshape(m, n), l=lu[0], u=lu[1], structure=self,
                         _flat=flat, _lu=lu)


@dataclass
class QPProblem:
    """min ½ x^T P x + q^T x  s.t.  l ≤ A x ≤ u (dense values; pattern from the structure)."""

    P: np.ndarray
    q: np.ndarray
    A: np.ndarray
    l: np.ndarray
    u: np.ndarray
    structure: QPStructure = field(repr=False)
    _flat: np.ndarray | None = field(default=None, repr=False, compare=False)  # P, q, A storage
    _lu: np.ndarray | None = field(default=None, repr=False, compare=False)    # [l; u] storage

    def reset_cost(self) -> None:
        if self._flat is not None:
            n = self.q.shape[0]
            self._flat[:n * n + n] = 0.0  # P and q are contiguous in the flat buffer
            return
        self.P[:] = 0.0
        self.q[:] = 0.0

    def block(self, b: RowBlock) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Views (A rows, l, u) of a block, to be written in place."""
        return self.A[b.rows], self.l[b.rows], self.u[b.rows]

    def is_finite(self) -> bool:
        # a NaN/inf anywhere in P, q, A makes the sum non-finite; l <= u is False for a NaN bound
        with np.errstate(invalid="ignore", over="ignore"):
            total = self.P.sum() + self.q.sum() + self.A.sum()
            return bool(np.isfinite(total) and (self.l <= self.u).all())

    def violation(self, x: np.ndarray) -> np.ndarray:
        """Per-row constraint violation max(l - Ax, Ax - u, 0) of a candidate x."""
        ax = fo.matmul(self.A, x)
        return np.maximum(np.maximum(self.l - ax, ax - self.u), 0.0)

    def objective(self, x: np.ndarray) -> float:
        return 0.5 * fo.dot(x, fo.matmul(self.P, x)) + fo.dot(self.q, x)

    def save(self, path) -> None:
        np.savez(path, P=self.P, q=self.q, A=self.A, l=self.l, u=self.u,
                 labels=np.array(self.structure.labels))


@dataclass
class SolveResult:
    status: str
    ok: bool
    x: np.ndarray | None      # χ (slack removed)
    slack: np.ndarray | None  # per row (0 on non-relaxable rows), relaxed solve only
    y: np.ndarray | None      # row duals
    iterations: int
    solve_time: float         # [s] wall time of update + solve


#: a row with a_iᵀ P⁻¹ a_i below this acts on nothing: DAQP leaves it out (its ``zero_tol``)
ZERO_ROW = 1e-11


def slack_weights(pb: QPProblem, relax_rows: np.ndarray, slack_weight: float) -> np.ndarray:
    """w_i = w_s / (a_iᵀ P⁻¹ a_i) of each relaxable row (fallback 1); a row that acts on
    nothing (a pair on a joint that cannot move it, an inactive pair: a_iᵀ P⁻¹ a_i <
    :data:`ZERO_ROW`) gets w_s, its slack fixed by its bound alone. P is positive definite (the
    regularisation R > 0 of eq. 10)."""
    rows = pb.A[relax_rows]
    factor = np.linalg.cholesky(pb.P)                   # P = L Lᵀ: a P⁻¹ a = ‖L⁻¹ a‖²
    z = np.linalg.solve(factor, rows.T)
    norm2 = np.einsum("ij,ij->j", z, z)
    return slack_weight / np.where(norm2 >= ZERO_ROW, norm2, 1.0)


def relaxed_problem(pb: QPProblem, relax_rows: np.ndarray, slack_weight: float):
    """(P, A, q) of the relaxed QP over [χ, s], one slack per relaxable row: P = diag(P, W),
    W = diag(:func:`slack_weights`), A = [A, E] with E the unit columns of the relaxable rows,
    q = [q, 0] (fallback 1, lifted: OSQP's form of what DAQP solves with soft rows)."""
    n, ns = pb.q.shape[0], len(relax_rows)
    P = np.zeros((n + ns, n + ns))
    P[:n, :n] = pb.P
    P[np.arange(n, n + ns), np.arange(n, n + ns)] = slack_weights(pb, relax_rows, slack_weight)
    A = np.zeros((pb.A.shape[0], n + ns))
    A[:, :n] = pb.A
    A[relax_rows, n + np.arange(ns)] = 1.0
    return P, A, np.concatenate([pb.q, np.zeros(ns)])


def row_slack(pb: QPProblem, x: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """The least slack s with l ≤ A x + s ≤ u on ``rows`` (0 on the others): a soft solve's."""
    ax = fo.matmul(pb.A[rows], x)
    slack = np.zeros(pb.A.shape[0])
    slack[rows] = np.minimum(np.maximum(ax, pb.l[rows]), pb.u[rows]) - ax
    return slack


def finite_clipped_bounds(pb: QPProblem, out: np.ndarray | None = None):
    """(l, u) clipped to ±1e30, or (None, None) when P, q, A hold a NaN/inf or a bound is NaN
    (``QPProblem.is_finite``); on the flat buffers of ``QPStructure.new_problem``: one sum and one
    clip of both bounds, into ``out`` (2, m) when given (OSQP's per-tick path, no allocation)."""
    if pb._flat is None or pb._lu is None:
        if not pb.is_finite():
            return None, None
        return clip_inf(pb.l), clip_inf(pb.u)
    with np.errstate(invalid="ignore", over="ignore"):
        total = float(pb._flat.sum())
        lu = np.maximum(pb._lu, -1e30, out=out)
        np.minimum(lu, 1e30, out=lu)
        if not (math.isfinite(total) and bool(np.less_equal(lu[0], lu[1]).all())):
            return None, None
    return lu[0], lu[1]


def clip_inf(v: np.ndarray) -> np.ndarray:
    """OSQP treats |bound| ≥ 1e30 as infinite (ufuncs: np.clip's Python wrapper is slow)."""
    return np.minimum(np.maximum(v, -1e30), 1e30)
