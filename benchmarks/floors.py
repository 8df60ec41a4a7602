"""Floors of the controller tick: what the libraries alone cost on the same inputs, same run.

- :class:`PinocchioFloor`: exactly the Pinocchio/coal calls ``RobotState.update`` makes
  (``computeAllTerms``; per frame ``updateFramePlacement``, ``getFrameJacobian``,
  ``getFrameVelocity``, ``getFrameClassicalAcceleration``; ``updateGeometryPlacements``, the
  obstacle placement, ``computeDistances``, and the reads of coal's results: ``min_distance`` and
  ``getNearestPoint1`` of every pair, which the obstacle rows need) on the RobotState's own model
  and geometry, with none of its processing; also ``computeAllTerms`` alone (the dynamics
  algorithms) and the reads alone.
- :class:`DaqpFloor`: ``daqp.solve`` called exactly as the controller's DaqpSolver last called it
  (same arrays, warm-start sense flags and settings): the solver floor of ``qp_solver: daqp``.
- :class:`OsqpFloor`: a second OSQP instance set up on the controller's fixed pattern and settings,
  fed the controller's own QP values (``QPProblem``) of each tick in the same sequence (so its warm
  start is the controller's), timed for the value update + solve through the extension object,
  plus OSQP's own C timers (``info.update_time + solve_time + polish_time``): the solver floor.
- :func:`saved_qp`: a ``QPProblem`` saved with ``QPProblem.save`` re-solved by a fresh OSQP, cold
  (setup + solve) and warm (solve again), from the file alone.

The mj_step floor is in ``sim_step.py``. Called from ``controller_tick.py`` inside its loop,
right after each tick, so a tick and its floors see the same load.

    .venv/bin/python benchmarks/floors.py --qp results/bench_qp.npz [--repetitions 2000]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import osqp
import pinocchio as pin
import scipy.sparse as sp

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import fmt, stats  # noqa: E402
from smooth_constraint_control.qp_support import daqp_sense  # noqa: E402

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class PinocchioFloor:
    """The binding calls of ``RobotState.update`` on a RobotState's model, data and geometry:
    ``computeAllTerms``; per frame ``updateFramePlacement``, ``getFrameJacobian``,
    ``getFrameVelocity``, ``getFrameClassicalAcceleration``; ``updateGeometryPlacements``, the
    obstacle's placement (set in place), ``computeDistances`` and the reads of coal's results the
    obstacle rows need (``min_distance`` and ``getNearestPoint1`` of every pair), in a data of its
    own, with none of the tick's processing."""

    def __init__(self, state):
        self.m, self.d = state.model, state.model.createData()
        self.fids = list(state._frame_ids.values())
        self.gm = state.geom_model
        self.gd = pin.GeometryData(self.gm) if self.gm is not None else None
        self.placement, self.results, self.nearest = {}, {}, {}
        if self.gm is not None:
            results = list(self.gd.distanceResults)
            for oid, g in state._obstacle_geom.items():
                self.placement[oid] = self.gd.oMg[g]
                r = state._pairs[oid]
                self.results[oid] = results[r.start:r.stop]
                self.nearest[oid] = [x.getNearestPoint1 for x in self.results[oid]]

    def time(self, q, qd, centres: dict) -> tuple[float, float, float]:
        """(all calls, computeAllTerms alone, the reads of coal's results alone) [s]."""
        m, d = self.m, self.d
        t0 = time.perf_counter()
        pin.computeAllTerms(m, d, q, qd)
        t1 = time.perf_counter()
        for fid in self.fids:
            pin.updateFramePlacement(m, d, fid)
            pin.getFrameJacobian(m, d, fid, _LWA)
            pin.getFrameVelocity(m, d, fid, _LWA)
            pin.getFrameClassicalAcceleration(m, d, fid, _LWA)
        reads = 0.0
        if self.gm is not None:
            pin.updateGeometryPlacements(m, d, self.gm, self.gd)
            for oid, c in centres.items():
                self.placement[oid].translation = c
            pin.computeDistances(self.gm, self.gd)
            t2 = time.perf_counter()
            for oid in centres:
                [r.min_distance for r in self.results[oid]]
                [f() for f in self.nearest[oid]]
            reads = time.perf_counter() - t2
        t3 = time.perf_counter()
        return t3 - t0, t1 - t0, reads


def _csc(mask: np.ndarray) -> tuple[sp.csc_matrix, np.ndarray]:
    """CSC pattern of a boolean mask and the flat (row-major) index of each stored entry."""
    rows, cols = np.nonzero(mask.T)          # column-major order
    pat = sp.csc_matrix((np.ones(len(rows)), (cols, rows)), shape=mask.shape)
    return pat, cols * mask.shape[1] + rows


class OsqpFloor:
    """OSQP alone on the controller's QPs: same pattern, same settings, same value sequence."""

    def __init__(self, controller):
        s = controller.structure
        self.n, self.m = s.var.n, s.m
        from whole_body_controller.osqp_solver import OsqpSolver
        cfg = controller.config   # the settings of qp_solver: osqp, whichever the controller uses
        self.settings = {**OsqpSolver.DEFAULTS, "eps_abs": cfg.eps_abs, "eps_rel": cfg.eps_rel,
                         "max_iter": cfg.max_iter, "polishing": cfg.polishing}
        self._P_pat, self._P_idx = _csc(np.triu(s.cost_pattern))
        self._A_pat, self._A_idx = _csc(s.A_pattern)
        self.solver = None

    def values(self, pb):
        """(P_x, q, A_x, l, u) of a QPProblem in the solver's CSC order, infinities at ±1e30."""
        Px = pb.P.reshape(-1)[self._P_idx]
        Ax = pb.A.reshape(-1)[self._A_idx]
        lo = np.clip(pb.l, -1e30, 1e30)
        hi = np.clip(pb.u, -1e30, 1e30)
        return Px, pb.q.copy(), Ax, lo, hi

    def time(self, pb) -> tuple[float, float, bool]:
        """(update + solve wall time, OSQP's own update + solve + polish time, solved) [s]."""
        Px, q, Ax, lo, hi = self.values(pb)
        if self.solver is None:
            self.solver = osqp.OSQP()
            P, A = self._P_pat.copy(), self._A_pat.copy()
            P.data, A.data = Px, Ax
            self.solver.setup(P, q, A, lo, hi, **self.settings)
            self.ext = self.solver._solver
        ext = self.ext
        t0 = time.perf_counter()
        ext.update_data_vec(q=q, l=lo, u=hi)
        ext.update_data_mat(P_x=Px, P_i=None, A_x=Ax, A_i=None)
        ext.solve()
        wall = time.perf_counter() - t0
        info = ext.info
        ok = info.status_val == osqp.SolverStatus.OSQP_SOLVED
        return wall, info.update_time + info.solve_time + info.polish_time, ok


class DaqpFloor:
    """DAQP alone on the controller's QPs: ``daqp.solve`` with the controller's own last call
    (the same H, f, A, bounds and warm-start sense flags, the same settings), the floor of
    ``qp_solver: daqp``."""

    def __init__(self, controller):
        import daqp
        self._solve = daqp.solve
        self.solver = controller.solver

    def time(self, pb) -> tuple[float, float, bool]:
        """(wall time of the solve, DAQP's own timers: set-up + solve, solved) [s]; ``pb`` only
        for an OSQP controller (its QP, cold)."""
        s = self.solver
        if getattr(s, "last_call", None) is None:   # an OSQP controller: its QP, cold
            lo, hi = np.clip(pb.l, -1e30, 1e30), np.clip(pb.u, -1e30, 1e30)
            sense = np.where(lo == hi, daqp_sense.EQUALITY, 0).astype(np.intc)
            args, settings = (np.ascontiguousarray(pb.P), pb.q.copy(), np.ascontiguousarray(pb.A),
                              hi, lo, sense), {"primal_tol": 1e-9}
        else:
            args, settings = s.last_call, s.settings
        t0 = time.perf_counter()
        _x, _f, flag, info = self._solve(*args, **settings)
        wall = time.perf_counter() - t0
        return wall, info["setup_time"] + info["solve_time"], flag == daqp_sense.OPTIMAL


def saved_qp(path: str | Path, repetitions: int = 500, settings: dict | None = None) -> dict:
    """A saved QPProblem (``QPProblem.save``) solved by a fresh OSQP: cold (setup + solve, a new
    instance each time) and warm (the same instance solving it again)."""
    f = np.load(path)
    P, q, A, lo, hi = f["P"], f["q"], f["A"], f["l"], f["u"]
    lo, hi = np.clip(lo, -1e30, 1e30), np.clip(hi, -1e30, 1e30)
    from whole_body_controller.osqp_solver import OsqpSolver
    settings = {**OsqpSolver.DEFAULTS, "polishing": True, **(settings or {})}
    Pc = sp.csc_matrix(np.triu(P))
    Ac = sp.csc_matrix(A)
    cold, warm, status = [], [], set()
    for _ in range(max(repetitions // 10, 3)):
        t0 = time.perf_counter()
        s = osqp.OSQP()
        s.setup(Pc, q, Ac, lo, hi, **settings)
        s._solver.solve()
        cold.append(time.perf_counter() - t0)
        status.add(s._solver.info.status)
    ext = s._solver
    for _ in range(repetitions):
        t0 = time.perf_counter()
        ext.solve()
        warm.append(time.perf_counter() - t0)
    return {"file": str(path), "n": int(P.shape[0]), "m": int(A.shape[0]), "cold": stats(cold),
            "warm": stats(warm), "status": sorted(status)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--qp", required=True, help="a QPProblem saved with QPProblem.save (.npz)")
    ap.add_argument("--repetitions", type=int, default=2000)
    args = ap.parse_args(argv)
    r = saved_qp(args.qp, args.repetitions)
    print(f"{r['file']}: n = {r['n']}, m = {r['m']}, status {r['status']}")
    print(f"  OSQP cold (setup + solve) median / p99 µs: {fmt(r['cold'])}")
    print(f"  OSQP warm (solve again)   median / p99 µs: {fmt(r['warm'])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
