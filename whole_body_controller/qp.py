"""The torque QP of eq. 10 as a value, and the OSQP solver that solves it with a fixed structure.

    χ* = argmin_χ ½ χ^T P χ + q^T χ     s.t.   l ≤ A χ ≤ u,        χ = [q̈, τ, F_c]

(the paper's ‖T(χ)‖²_Q + ‖χ‖²_R with A χ = b as rows with l = u and G χ ≤ h as rows with
l = -inf). :class:`QPProblem` is the value (dense arrays you can print, save with :meth:`save`,
or hand to a test); :class:`QPStructure` gives every constraint a fixed slice of rows and a fixed
sparsity pattern at set-up, so each tick the pieces only write values into their slice and
:class:`OsqpSolver` calls ``update(Px=, Ax=, q=, l=, u=)`` on an instance set up once
(warm-started from the previous solution).

Relaxation (fallback 1): :meth:`OsqpSolver.solve` with ``relaxed=True`` uses a second instance
whose variables are [χ, s] with one slack per *relaxable* row, l ≤ A χ + s ≤ u, and the cost
½ w_s ‖s‖² (w_s large), so an infeasible set of relaxable rows (joint limits, obstacles, force
bounds) still has a solution that violates them as little as possible. Equality rows (equation of
motion, rigid contact) and the torque limits are never relaxed.

Tolerances: OSQP ``eps_abs``/``eps_rel`` (defaults 1e-6 here; the tests that compare with
Pinocchio's ABA to 1e-8 use 1e-9 with polishing), ``max_iter`` bounded so a tick has a bounded
time; only ``OSQP_SOLVED`` is accepted (an inaccurate or failed solve is never fed forward).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import daqp
import numpy as np
import osqp
import scipy.sparse as sp

from smooth_constraint_control.qp_support import daqp_sense
from smooth_constraint_control.qp_support.osqp_interrupt import raise_if_interrupted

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
        ax = self.A @ x
        return np.maximum(np.maximum(self.l - ax, ax - self.u), 0.0)

    def objective(self, x: np.ndarray) -> float:
        return float(0.5 * x @ self.P @ x + self.q @ x)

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


def _csc_pattern(mask: np.ndarray) -> sp.csc_matrix:
    rows, cols = np.nonzero(mask.T)  # column-major order: (col, row) pairs sorted by col then row
    return sp.csc_matrix((np.ones(len(rows)), (cols, rows)), shape=mask.shape)


class OsqpSolver:
    """OSQP set up once on the structure's fixed pattern; values updated each tick, warm-started."""

    DEFAULTS = dict(eps_abs=1e-6, eps_rel=1e-6, max_iter=4000, polishing=False,
                    warm_starting=True, verbose=False, adaptive_rho=True, check_termination=10)

    def __init__(self, structure: QPStructure, slack_weight: float = 1e6, **settings):
        self.s = structure
        self.settings = {**self.DEFAULTS, **settings}
        self.slack_weight = float(slack_weight)
        n, m = structure.var.n, structure.m
        # hard problem: pattern of P (upper triangle) and A
        self._P_mask = np.triu(structure.cost_pattern)
        self._A_mask = structure.A_pattern
        # relaxed problem: [χ, s], one slack column per relaxable row
        self._relax_rows = np.flatnonzero(structure.relaxable)
        ns = len(self._relax_rows)
        Pr = np.zeros((n + ns, n + ns), dtype=bool)
        Pr[:n, :n] = self._P_mask
        Pr[np.arange(n, n + ns), np.arange(n, n + ns)] = True
        Ar = np.zeros((m, n + ns), dtype=bool)
        Ar[:, :n] = self._A_mask
        Ar[self._relax_rows, n + np.arange(ns)] = True
        self._Pr_mask, self._Ar_mask = Pr, Ar
        self._hard = None
        self._relaxed = None
        self._gather_pb = None
        self._gather_idx = None

    def _setup(self, P_mask, A_mask, problem_P, problem_A, q, l, u):
        solver = osqp.OSQP()
        Ppat = _csc_pattern(P_mask)
        Apat = _csc_pattern(A_mask)
        Ppat.data = problem_P.T[P_mask.T].astype(float)
        Apat.data = problem_A.T[A_mask.T].astype(float)
        solver.setup(Ppat, q, Apat, _clip_inf(l), _clip_inf(u), **self.settings)
        return solver

    def _gather(self, pb: QPProblem):
        """Index map of the hard problem's OSQP values (P_x, q, A_x in CSC order) into ``pb._flat``.

        Computed once per problem object; ``None`` for a problem without the flat storage (one
        built by hand or loaded), which then takes the general path of :meth:`solve`."""
        if pb is self._gather_pb:
            return self._gather_idx
        idx = None
        if pb._flat is not None and pb._lu is not None:
            n, m = self.s.var.n, self.s.m
            pr, pc = np.nonzero(self._P_mask.T)   # (col, row) pairs in CSC order
            ar, ac = np.nonzero(self._A_mask.T)
            idx = np.concatenate([pc * n + pr, n * n + np.arange(n), n * n + n + ac * n + ar])
            self._nPx = len(pr)
            self._vals = np.empty(len(idx))
            self._Px = self._vals[:self._nPx]
            self._qv = self._vals[self._nPx:self._nPx + n]
            self._Ax = self._vals[self._nPx + n:]
            self._lu_clip = np.empty((2, m))
        self._gather_pb, self._gather_idx = pb, idx
        return idx

    def clipped_bounds(self) -> np.ndarray | None:
        """[l; u] of the last fast-path hard solve clipped to ±1e30 (OSQP's infinity), or None."""
        return self._lu_clip if self._gather_idx is not None else None

    def solve(self, pb: QPProblem, relaxed: bool = False) -> SolveResult:
        if not relaxed and self._hard is not None:
            idx = self._gather(pb)
            if idx is not None:
                return self._solve_fast(pb, idx)
        return self._solve_general(pb, relaxed)

    def _solve_fast(self, pb: QPProblem, idx: np.ndarray) -> SolveResult:
        """The per-tick hard solve: one gather of the values through the precomputed index map,
        one clip of both bounds, the extension's value updates, warm-started solve. Same checks
        as the general path (non-finite data refused, only OSQP_SOLVED accepted)."""
        t0 = time.perf_counter()
        lo, hi = _finite_clipped_bounds(pb, out=self._lu_clip)
        if lo is None:
            return SolveResult("non_finite_problem", False, None, None, None, 0,
                               time.perf_counter() - t0)
        np.take(pb._flat, idx, out=self._vals)
        try:
            _update(self._hard, self._Px, self._Ax, self._qv, lo, hi)
            info, x, y = _solve(self._hard)
        except Exception as exc:  # noqa: BLE001 - a solver exception is a failed tick, not a crash
            self._hard = self._relaxed = None  # re-create on the next tick
            return SolveResult(f"solver_error: {exc}", False, None, None, None, 0,
                               time.perf_counter() - t0)
        elapsed = time.perf_counter() - t0
        if info.status_val != osqp.SolverStatus.OSQP_SOLVED or x is None \
                or not math.isfinite(float(x.sum())):
            return SolveResult(info.status, False, None, None, None, info.iter, elapsed)
        return SolveResult(info.status, True, x, None, y, info.iter, elapsed)

    def _solve_general(self, pb: QPProblem, relaxed: bool) -> SolveResult:
        t0 = time.perf_counter()
        if not pb.is_finite():
            return SolveResult("non_finite_problem", False, None, None, None, 0,
                               time.perf_counter() - t0)
        l, u = _clip_inf(pb.l), _clip_inf(pb.u)
        try:
            if not relaxed:
                if self._hard is None:
                    self._hard = self._setup(self._P_mask, self._A_mask, pb.P, pb.A, pb.q, pb.l, pb.u)
                else:
                    _update(self._hard, pb.P.T[self._P_mask.T], pb.A.T[self._A_mask.T], pb.q, l, u)
                solver = self._hard
            else:
                P, A, q = relaxed_problem(pb, self._relax_rows, self.slack_weight)
                if self._relaxed is None:
                    self._relaxed = self._setup(self._Pr_mask, self._Ar_mask, P, A, q, pb.l, pb.u)
                else:
                    _update(self._relaxed, P.T[self._Pr_mask.T], A.T[self._Ar_mask.T], q, l, u)
                solver = self._relaxed
            info, x, y = _solve(solver)
        except Exception as exc:  # noqa: BLE001 - a solver exception is a failed tick, not a crash
            self._hard = self._relaxed = None  # re-create on the next tick
            return SolveResult(f"solver_error: {exc}", False, None, None, None, 0,
                               time.perf_counter() - t0)
        elapsed = time.perf_counter() - t0
        status = info.status
        ok = info.status_val == osqp.SolverStatus.OSQP_SOLVED and x is not None \
            and bool(np.all(np.isfinite(x)))
        res_iter = info.iter
        n = self.s.var.n
        if not ok:
            return SolveResult(status, False, None, None, None, res_iter, elapsed)
        slack = None
        if relaxed:
            slack = np.zeros(pb.A.shape[0])
            slack[self._relax_rows] = x[n:]
        return SolveResult(status, True, np.array(x[:n]), slack, np.array(y), res_iter, elapsed)

    def warm_start(self, x: np.ndarray) -> None:
        if self._hard is not None:
            self._hard.warm_start(x=x)


class DaqpSolver:
    """The same QP (and its relaxed form) by DAQP: a dual active-set method on the dense problem.

    ``qp_solver: daqp``. The controller's QP is small and dense (17 variables, ~55 rows on the
    LWR), so an exact active-set solve is cheaper than ADMM: no iteration count that grows when the
    active set changes, no tolerance to set (``benchmarks/controller_tick.py`` times both on the
    same ticks, and the solutions agree to ~1e-10). Rows with l = u are equalities (DAQP's
    IMMUTABLE), the rest two-sided inequalities; each solve starts from the previous tick's active
    set, and a solve that fails from it is retried once cold. H = P must be positive definite: R > 0
    (eq. 10's regularisation, checked by the config) makes it so. Same result type and checks as
    :class:`OsqpSolver`: a status other than optimal, or a non-finite x, is a failure."""

    def __init__(self, structure: QPStructure, slack_weight: float = 1e6, *,
                 iter_limit: int = 1000, primal_tol: float = 1e-9):
        self._daqp = daqp
        self.s = structure
        self.slack_weight = float(slack_weight)
        self.settings = dict(iter_limit=int(iter_limit), primal_tol=float(primal_tol))
        self._relax_rows = np.flatnonzero(structure.relaxable)
        self._last: np.ndarray | None = None     # sense flags of the last hard solution

    def solve(self, pb: QPProblem, relaxed: bool = False) -> SolveResult:
        t0 = time.perf_counter()
        lo, hi = _finite_clipped_bounds(pb)
        if lo is None:
            return SolveResult("non_finite_problem", False, None, None, None, 0,
                               time.perf_counter() - t0)
        eq = lo == hi
        base = np.where(eq, daqp_sense.EQUALITY, 0).astype(np.intc)
        n = self.s.var.n
        if relaxed:
            H, A, f = relaxed_problem(pb, self._relax_rows, self.slack_weight)
            starts = [base]
        else:
            H, A, f = np.ascontiguousarray(pb.P), np.ascontiguousarray(pb.A), np.ascontiguousarray(pb.q)
            starts = [base] if self._last is None else [np.where(eq, base, self._last), base]
        iters = 0
        status = "not solved"
        for sense in starts:
            try:
                x, _f, flag, info = self._daqp.solve(H, f, A, hi, lo, sense, **self.settings)
            except Exception as exc:  # noqa: BLE001 - a solver exception is a failed tick
                self._last = None
                return SolveResult(f"solver_error: {exc}", False, None, None, None, iters,
                                   time.perf_counter() - t0)
            iters += int(info["iterations"])
            x = np.asarray(x, float)
            status = "solved" if flag == daqp_sense.OPTIMAL else f"daqp exit flag {flag}"
            if flag == daqp_sense.OPTIMAL and math.isfinite(float(x.sum())):
                break
        else:
            if not relaxed:
                self._last = None
            return SolveResult(status, False, None, None, None, iters, time.perf_counter() - t0)
        lam = np.asarray(info["lam"], float)   # > 0: upper bound active, < 0: lower (OSQP's y)
        if not relaxed:
            self._last = daqp_sense.active_set(lam)
        elapsed = time.perf_counter() - t0
        slack = None
        if relaxed:
            slack = np.zeros(pb.A.shape[0])
            slack[self._relax_rows] = x[n:]
        return SolveResult(status, True, x[:n].copy(), slack, lam, iters, elapsed)


def relaxed_problem(pb: QPProblem, relax_rows: np.ndarray, slack_weight: float):
    """(P, A, q) of the relaxed QP over [χ, s], one slack per relaxable row: P = diag(P, w I),
    A = [A, E] with E the unit columns of the relaxable rows, q = [q, 0] (fallback 1)."""
    n, ns = pb.q.shape[0], len(relax_rows)
    P = np.zeros((n + ns, n + ns))
    P[:n, :n] = pb.P
    P[np.arange(n, n + ns), np.arange(n, n + ns)] = slack_weight
    A = np.zeros((pb.A.shape[0], n + ns))
    A[:, :n] = pb.A
    A[relax_rows, n + np.arange(ns)] = 1.0
    return P, A, np.concatenate([pb.q, np.zeros(ns)])


def _update(solver: osqp.OSQP, Px, Ax, q, l, u) -> None:
    """Values-only update on the fixed pattern. The extension object is called directly when
    present: ``OSQP.update``/``solve`` of osqp 1.x add ~70 µs of Python bookkeeping per tick
    (a derivative cache and result namespaces) that the controller does not use."""
    ext = getattr(solver, "_solver", None)
    if ext is None:
        solver.update(Px=Px, Ax=Ax, q=q, l=l, u=u)
        return
    ext.update_data_vec(q=q, l=l, u=u)
    ext.update_data_mat(P_x=Px, P_i=None, A_x=Ax, A_i=None)


def _solve(solver: osqp.OSQP):
    """(info, x, y) of a solve (see :func:`_update` for why the extension is called directly)."""
    ext = getattr(solver, "_solver", None)
    if ext is None:
        res = solver.solve(raise_error=False)
        raise_if_interrupted(res.info.status_val)
        return res.info, res.x, res.y
    ext.solve()
    raise_if_interrupted(ext.info.status_val)
    sol = ext.solution
    return ext.info, np.array(sol.x), np.array(sol.y)


def _finite_clipped_bounds(pb: QPProblem, out: np.ndarray | None = None):
    """(l, u) clipped to ±1e30, or (None, None) when P, q, A hold a NaN/inf or a bound is NaN
    (``QPProblem.is_finite``); on the flat buffers of ``QPStructure.new_problem``: one sum and one
    clip of both bounds, into ``out`` (2, m) when given (OSQP's per-tick path, no allocation)."""
    if pb._flat is None or pb._lu is None:
        if not pb.is_finite():
            return None, None
        return _clip_inf(pb.l), _clip_inf(pb.u)
    with np.errstate(invalid="ignore", over="ignore"):
        total = float(pb._flat.sum())
        lu = np.maximum(pb._lu, -1e30, out=out)
        np.minimum(lu, 1e30, out=lu)
        if not (math.isfinite(total) and bool(np.less_equal(lu[0], lu[1]).all())):
            return None, None
    return lu[0], lu[1]


def _clip_inf(v: np.ndarray) -> np.ndarray:
    """OSQP treats |bound| ≥ 1e30 as infinite (ufuncs: np.clip's Python wrapper is slow)."""
    return np.minimum(np.maximum(v, -1e30), 1e30)
