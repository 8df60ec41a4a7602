"""OSQP on the fixed structure of the torque QP (``qp_solver: osqp``): set up once, values updated
each tick, warm-started (:mod:`.qp` has the problem and the relaxation).

Tolerances: OSQP ``eps_abs``/``eps_rel`` (defaults 1e-6 here; the tests that compare with
Pinocchio's ABA to 1e-8 use 1e-9 with polishing), ``max_iter`` bounded so a tick has a bounded
time; only ``OSQP_SOLVED`` is accepted.
"""

from __future__ import annotations

import math
import time

import numpy as np
import osqp
import scipy.sparse as sp

from smooth_constraint_control.qp_support.osqp_interrupt import raise_if_interrupted

from .qp import QPProblem, QPStructure, SolveResult, clip_inf, finite_clipped_bounds, relaxed_problem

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
        self.kernels = None      # no compiled part (DaqpSolver has one)
        self.native = None       # no C entry point bound (DaqpSolver.bind)

    def discard_prepared(self) -> None:
        """(Nothing is prepared for OSQP by the compiled build.)"""

    def _setup(self, P_mask, A_mask, problem_P, problem_A, q, l, u):
        solver = osqp.OSQP()
        Ppat = _csc_pattern(P_mask)
        Apat = _csc_pattern(A_mask)
        Ppat.data = problem_P.T[P_mask.T].astype(float)
        Apat.data = problem_A.T[A_mask.T].astype(float)
        solver.setup(Ppat, q, Apat, clip_inf(l), clip_inf(u), **self.settings)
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

    def configure(self, cfg) -> None:
        self.slack_weight = float(cfg.slack_weight)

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
        lo, hi = finite_clipped_bounds(pb, out=self._lu_clip)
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
        l, u = clip_inf(pb.l), clip_inf(pb.u)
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
