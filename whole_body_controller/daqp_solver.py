"""DAQP (dual active set, exact) on the torque QP (``qp_solver: daqp``, the default): each
solve starts from the previous tick's active set (:mod:`.qp` has the problem and the relaxation).

With the compiled path, the hard QP is solved inside the compiled QP build by DAQP's C function
on the problem's own buffers (qp_support.daqp_native, :func:`.compiled.daqp_solve`): the same
function on the same inputs as ``daqp.solve``, so the same x and λ; the relaxed QP (a fallback)
always goes through ``daqp.solve``: the hard QP's own rows with the relaxable ones SOFT (:mod:`.qp`
gives the weights this means), no slack variables added."""

from __future__ import annotations

import math
import time

import daqp
import numpy as np

from smooth_constraint_control.qp_support import daqp_native, daqp_sense

from .qp import QPProblem, QPStructure, SolveResult, finite_clipped_bounds, row_slack

def unbound_native(n: int) -> tuple:
    """What :meth:`DaqpSolver.prepare_buffers` gives after its flags when DAQP's C function is
    not bound: no pointers, result and problem words, x, λ, then the compact buffers (A, [l; u],
    sense, λ, rows), all empty (the compiled build never reads them then)."""
    words = np.zeros(16, np.int32)
    return (np.zeros(4, np.int64), words, words, np.zeros(0), np.zeros(0), np.zeros((0, n)),
            np.zeros((2, 0)), np.zeros(0, np.intc), np.zeros(0), np.zeros(0, np.int64))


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
                 iter_limit: int = 1000, primal_tol: float = 1e-9, kernels=None):
        self._daqp = daqp
        self.s = structure
        self.settings = dict(iter_limit=int(iter_limit), primal_tol=float(primal_tol))
        self._set_slack_weight(slack_weight)
        self._relax_rows = np.flatnonzero(structure.relaxable)
        self._relaxable = np.asarray(structure.relaxable, bool)
        m = structure.m
        self._soft_flags = np.where(structure.relaxable, daqp_sense.SOFT, 0).astype(np.intc)
        self._soft_last: np.ndarray | None = None  # sense flags of the last relaxed solution
        self.last_relaxed_call = None   # (H, f, A, hi, lo, sense, settings) of it (benchmarks)
        # preallocated inputs: clipped bounds [lo; hi], sense flags (warm, cold), last active set
        self._lu_clip = np.empty((2, m))
        self._sense, self._base = np.zeros(m, np.intc), np.zeros(m, np.intc)
        self._last_buf = np.zeros(m, np.intc)
        self._last: np.ndarray | None = None     # sense flags of the last hard solution
        self._python_call = None        # the inputs of the last daqp.solve of the hard QP
        self._prepared = None
        #: compiled checks and sense flags (whole_body_controller.compiled), None = NumPy
        self.kernels = kernels
        #: DAQP's C function on the bound problem's buffers (bind), None = daqp.solve
        self.native: daqp_native.NativeQP | None = None
        self.native_soft: daqp_native.NativeQP | None = None    # the relaxed QP's (bind)
        self._native_pb = None
        self._compact_of = None     # the problem whose rows the compact buffers hold this tick
        self._soft_last_buf = np.zeros(m, np.intc)
        self._x, self._lam = np.empty(structure.var.n), np.empty(m)
        self._no_native = unbound_native(structure.var.n)
        self._compact = self._no_native[5:]     # (the compact buffers: bind makes them)

    def configure(self, cfg) -> None:
        self._set_slack_weight(cfg.slack_weight)

    def _set_slack_weight(self, weight: float) -> None:
        """w_s of the relaxed QP: DAQP's ``rho_soft`` = 1 / w_s on the normalised rows."""
        self.slack_weight = float(weight)
        self._soft_settings = {**self.settings, "rho_soft": 1.0 / self.slack_weight}
        if getattr(self, "native_soft", None) is not None:
            self.native_soft.settings.rho_soft = self._soft_settings["rho_soft"]

    def bind(self, pb: QPProblem) -> bool:
        """Solve ``pb`` (a problem of :meth:`QPStructure.new_problem`, whose buffers never move)
        by DAQP's C function from compiled code from now on; False (daqp.solve stays) without the
        compiled kernels or with a daqp whose structs daqp_native does not know."""
        if self.kernels is None or pb._flat is None or not daqp_native.available():
            return False
        m, n = pb.A.shape
        # DAQP solves the rows with a finite bound only, copied in order into these buffers by
        # the compiled build (compiled.daqp_compact); its λ goes back to the problem's rows
        self._compact = (np.zeros((m, n)), np.empty((2, m)), np.zeros(m, np.intc), np.empty(m),
                         np.zeros(m, np.int64))
        A_c, lu_c, sense_c, lam_c, _rows = self._compact
        self.native = daqp_native.NativeQP(pb.P, pb.q, A_c, lu_c[1], lu_c[0], sense_c, self._x,
                                           lam_c, self.settings)
        # the relaxed QP on the same rows: the same buffers, DAQP's soft settings (rho_soft)
        self.native_soft = daqp_native.NativeQP(pb.P, pb.q, A_c, lu_c[1], lu_c[0], sense_c,
                                                self._x, lam_c, self._soft_settings)
        self._native_pb = pb
        self._python_call = None
        return True

    @property
    def last_call(self):
        """(H, f, A, upper, lower, sense) of the last hard solve, as DAQP was given it (the
        benchmarks' floor solves the same); None before the first."""
        if self._python_call is not None or self.native is None:
            return self._python_call
        A_c, lu_c, sense_c, _lam, _rows = self._compact
        k = int(self.native.problem_words[daqp_native.PROBLEM_M])
        pb = self._native_pb
        return pb.P, pb.q, A_c[:k], lu_c[1, :k], lu_c[0, :k], sense_c[:k]

    def prepare_buffers(self, pb: QPProblem):
        """The buffers the compiled QP build fills (CompiledBuild.build): clipped bounds, warm
        sense, cold sense, last active set, has one (:func:`.compiled.daqp_prepare`), and whether it
        solves ``pb`` itself too, with DAQP's pointers, result words, x and λ
        (:func:`.compiled.daqp_solve`)."""
        solve = self.native is not None and pb is self._native_pb
        native = (self.native.pointers, self.native.result_words, self.native.problem_words,
                  self._x, self._lam, *self._compact) if solve else self._no_native
        return (self._lu_clip, self._sense, self._base, self._last_buf, self._last is not None,
                solve, *native)

    def has_last(self) -> bool:
        """A last active set to warm-start from (the compiled build's ``has_last``)."""
        return self._last is not None

    def prepared(self, pb: QPProblem, ok: bool, solved: bool = False, flag: int = 0,
                 iterations: int = 0, seconds: float = 0.0) -> None:
        """The compiled build just filled the buffers for ``pb`` (``ok``: the data is finite) and,
        if it solved it too, DAQP's exit flag, iterations and time (``solved``: optimal with a
        finite x, its active set stored): the next :meth:`solve` of ``pb`` uses them."""
        self._prepared = (pb, ok, solved, flag, iterations, seconds)
        self._compact_of = None

    def discard_prepared(self) -> None:
        """Forget a build that was not solved (a tick that failed in between)."""
        self._prepared = None

    def _native_result(self, solved: bool, flag: int, iterations: int,
                       seconds: float) -> SolveResult:
        """The solve the compiled build made; its time is DAQP's own (set-up + solve, every
        attempt): the wall time of the Python calls is not there to measure."""
        status = "solved" if flag == daqp_sense.OPTIMAL else f"daqp exit flag {flag}"
        self._python_call = None
        self._compact_of = self._native_pb      # (DAQP was called: its rows are compact)
        if not solved:
            self._last = None
            return SolveResult(status, False, None, None, None, iterations, seconds)
        self._last = self._last_buf
        return SolveResult(status, True, self._x.copy(), None, self._lam.copy(), iterations,
                           seconds)

    def _inputs(self, pb: QPProblem, prepared=None):
        """(lo, hi, warm sense, cold sense) of the hard QP on the problem's own buffers, or None
        for non-finite data. The warm sense is the last active set off the equality rows."""
        if prepared is not None:
            if not prepared[1]:
                return None
            lu = self._lu_clip
            return lu[0], lu[1], self._sense, self._base
        k = self.kernels
        if k is not None and pb._flat is not None and pb._lu is not None:
            last = self._last
            if not k.daqp_prepare(pb._flat, pb._lu, self._lu_clip, self._sense, self._base,
                                  self._last_buf, last is not None):
                return None
            lu = self._lu_clip
            return lu[0], lu[1], self._sense, self._base
        lo, hi = finite_clipped_bounds(pb, out=self._lu_clip if pb._lu is not None else None)
        if lo is None:
            return None
        eq = lo == hi
        base = np.where(eq, daqp_sense.EQUALITY, 0).astype(np.intc)
        warm = base if self._last is None else np.where(eq, base, self._last).astype(np.intc)
        return lo, hi, warm, base

    def solve(self, pb: QPProblem, relaxed: bool = False) -> SolveResult:
        t0 = time.perf_counter()
        prepared, self._prepared = self._prepared, None
        if prepared is None or prepared[0] is not pb:
            prepared = None
        elif prepared[1] and prepared[3] and not relaxed:     # solved by the compiled build
            return self._native_result(*prepared[2:])
        if relaxed and pb is self._compact_of and self.native_soft is not None:
            return self._solve_relaxed_native(pb, t0)
        inputs = self._inputs(pb, prepared)
        if inputs is None:
            return SolveResult("non_finite_problem", False, None, None, None, 0,
                               time.perf_counter() - t0)
        lo, hi, warm, base = inputs
        if relaxed:
            return self._solve_relaxed(pb, lo, hi, base, t0)
        if pb._flat is not None:   # the problem's own C-contiguous buffers (new_problem)
            H, A, f = pb.P, pb.A, pb.q
        else:
            H, A, f = (np.ascontiguousarray(pb.P), np.ascontiguousarray(pb.A),
                       np.ascontiguousarray(pb.q))
        starts = (base,) if self._last is None else (warm, base)
        self._python_call = (H, f, A, hi, lo, starts[0])   # the first solve's inputs (benchmarks)
        x, lam, status, iters = self._attempts(H, f, A, hi, lo, starts, self.settings,
                                               (daqp_sense.OPTIMAL,))
        if x is None:
            self._last = None
            return SolveResult(status, False, None, None, None, iters, time.perf_counter() - t0)
        self._store_active_set(lam)
        return SolveResult(status, True, x, None, lam, iters, time.perf_counter() - t0)

    def _solve_relaxed(self, pb: QPProblem, lo, hi, base, t0: float) -> SolveResult:
        """Fallback 1 (:mod:`.qp`): the hard QP with its relaxable rows SOFT, on the rows with a
        finite bound only (a row bounded on neither side never binds: the same optimum, and
        tens of obstacles leave most of their pair rows unbounded), warm-started from the last
        relaxed solution's active set (the fallback tends to last several ticks), then cold."""
        rows = np.flatnonzero((lo > -1e30) | (hi < 1e30))
        base_r, soft_r = base[rows], self._soft_flags[rows]
        cold = base_r | soft_r
        starts = (cold,)
        if self._soft_last is not None:
            warm = np.where(base_r == daqp_sense.EQUALITY, base_r, self._soft_last[rows]) | soft_r
            starts = (warm.astype(np.intc), cold)
        call = (np.ascontiguousarray(pb.P), np.ascontiguousarray(pb.q), pb.A[rows], hi[rows],
                lo[rows])
        self.last_relaxed_call = (*call, starts[0], self._soft_settings)
        x, lam, status, iters = self._attempts(*call, starts, self._soft_settings,
                                               (daqp_sense.OPTIMAL, daqp_sense.SOFT_OPTIMAL))
        if x is None:
            self._soft_last = None
            return SolveResult(status, False, None, None, None, iters, time.perf_counter() - t0)
        self._soft_last = np.zeros(pb.A.shape[0], np.intc)
        self._soft_last[rows] = daqp_sense.active_set(lam)
        lam_all = np.zeros(pb.A.shape[0])
        lam_all[rows] = lam
        return SolveResult(status, True, x, row_slack(pb, x, self._relax_rows), lam_all, iters,
                           time.perf_counter() - t0)

    def _solve_relaxed_native(self, pb: QPProblem, t0: float) -> SolveResult:
        """:meth:`_solve_relaxed` by DAQP's C function on the rows the compiled build gave the
        hard QP this tick (the same rows: those with a finite bound), in the kernel
        (:func:`.compiled.daqp_relaxed`): the same x, λ and active sets as through daqp.solve."""
        soft, last = self.native_soft, self._soft_last
        if last is not None and last is not self._soft_last_buf:
            self._soft_last_buf[:] = last
        _A, _lu, sense_c, lam_c, rows_c = self._compact
        k = int(self.native.problem_words[daqp_native.PROBLEM_M])
        ok, flag, iters = self.kernels.daqp_relaxed(
            soft.pointers, soft.result_words, soft.problem_words, k, self._base,
            self._soft_flags, self._soft_last_buf, last is not None, self._x, self._lam, lam_c,
            sense_c, rows_c)
        status = "solved" if flag in (daqp_sense.OPTIMAL, daqp_sense.SOFT_OPTIMAL) \
            else f"daqp exit flag {flag}"
        self.last_relaxed_call = (*self.last_call[:5], sense_c[:k], self._soft_settings)
        if not ok:
            self._soft_last = None
            return SolveResult(status, False, None, None, None, iters, time.perf_counter() - t0)
        self._soft_last = self._soft_last_buf
        x = self._x.copy()
        rows = rows_c[:k]
        rows = rows[self._relaxable[rows]]   # (the other relaxable rows are unbounded: slack 0)
        return SolveResult(status, True, x, row_slack(pb, x, rows), self._lam.copy(), iters,
                           time.perf_counter() - t0)

    def _attempts(self, H, f, A, hi, lo, starts, settings, accepted):
        """``daqp.solve`` from each start in turn until one is accepted (an exit flag in
        ``accepted`` and a finite x): (x, λ, status, iterations), x None if none was."""
        iters, status = 0, "not solved"
        for sense in starts:
            try:
                x, _f, flag, info = self._daqp.solve(H, f, A, hi, lo, sense, **settings)
            except Exception as exc:  # noqa: BLE001 - a solver exception is a failed tick
                return None, None, f"solver_error: {exc}", iters
            iters += int(info["iterations"])
            status = "solved" if flag in accepted else f"daqp exit flag {flag}"
            if flag in accepted and (math.isfinite(x @ x) or np.all(np.isfinite(x))):
                return x, info["lam"], status, iters   # λ > 0: upper bound active, < 0: lower
        return None, None, status, iters

    def _store_active_set(self, lam: np.ndarray) -> None:
        """The next warm start: the solution's active set (daqp_sense.active_set), in place."""
        if self.kernels is not None:
            self.kernels.active_set(lam, self._last_buf)
        else:
            self._last_buf[:] = daqp_sense.active_set(lam)
        self._last = self._last_buf
