"""One smoother tick (3 obstacle axes + 1 force bound) for N = 50, 150, 300 and each QP form:
median and p99 wall time, solver iterations, non-optimal solves, and the distance of the obstacle
path from the exact (DAQP) run -- the numbers behind the default forms (docs/smoother.md).

    .venv/bin/python benchmarks/smoother_tick.py [--reps 3] [--duration 4.0] [--quick]

Schedule: E2-like obstacle jumps (0.35 m toward the robot at 1.003 s, away at 2.507 s, off the
10 ms grid) and E1-like force drops (50 -> 12 N at 1.2 s, 16 N at 2.0 s, 0 N at 3.1 s), so jumps
keep entering the preview. Each (N, form) is run ``reps`` times over ``duration`` of sim time;
the timing is of ``step_force`` + ``step_obstacles`` only (previews are built outside it).
Forms: the force MPC in OSQP ``sparse`` (states and inputs as variables, dynamics as equality
rows) or ``condensed`` (inputs only); the obstacle QP with ``daqp`` (condensed, active set) or
OSQP ``osqp_sparse`` / ``osqp_condensed``; the default forms (``banded``, both) also with the
banded box QP's NumPy reference loop in place of its compiled loop (``banded (NumPy loop)``).
"""

from __future__ import annotations

import argparse
import contextlib
import time

import numpy as np

from constraint_smoother.config import SmootherConfig
from constraint_smoother.solvers import banded_box_qp as box
from constraint_smoother.smoother import ConstraintSmoother, preview_of
from smooth_constraint_control.contract.bounds import ForceLimitPreview, ObstaclePreview

F_T = np.array([0.0, 1.2, 2.0, 3.1])
F_V = np.array([[50.0], [12.0], [16.0], [0.0]])
O_T = np.array([0.0, 1.003, 2.507])
C0 = np.array([0.56, 0.40, 0.27])
O_C = np.array([[C0], [C0 - [0.0, 0.35, 0.0]], [C0]])

# the scenarios' ids (the core config's own defaults have none: in a running system they are the
# scenario's, SmootherConfig)
IDS = dict(force_bound_ids=("contact_normal",), obstacle_ids=("obstacle_1",), obstacle_radii=(0.05,))

COMBOS = [("sparse", "osqp_sparse"), ("condensed", "osqp_condensed"),
          ("banded", "banded (NumPy loop)"), ("banded", "banded"), ("sparse", "daqp"),
          ("condensed", "daqp")]
#: the default forms with banded_box_qp's NumPy reference loop instead of its compiled loop
NUMPY_LOOP = "banded (NumPy loop)"


def run(N: int, force_form: str, solver: str, duration: float, method: str, ratio: float):
    if solver == NUMPY_LOOP:
        with numpy_loop():
            return run(N, force_form, "banded", duration, method, ratio)
    cfg = SmootherConfig(method=method, preview_horizon=N * 0.01, alpha=ratio, beta=1.0,
                         force_form=force_form, obstacle_solver=solver, **IDS)
    s = ConstraintSmoother(cfg)
    tf, to, path, events = [], [], [], []
    for k in range(int(round(duration / cfg.mpc_step))):
        t = round(k * cfg.mpc_step, 9)
        ft, fv = preview_of(F_T, F_V, t, cfg.preview_horizon)
        ot, oc = preview_of(O_T, O_C, t, cfg.preview_horizon)
        s.set_force_preview(ForceLimitPreview(t, ("contact_normal",), ft, fv))
        s.set_obstacle_preview(ObstaclePreview(t, ("obstacle_1",), ot, oc))
        t0 = time.perf_counter()
        s.step_force(t)
        t1 = time.perf_counter()
        o = s.step_obstacles(t)
        t2 = time.perf_counter()
        tf.append(t1 - t0)
        to.append(t2 - t1)
        path.append(o.positions[0, 0].copy())
        events += s.pop_events()
    return np.array(tf), np.array(to), np.array(path), events


@contextlib.contextmanager
def numpy_loop():
    """banded_box_qp's reference loop (NumPy) in place of its compiled loop, for the block."""
    solve = box.solve_box_qp
    box.solve_box_qp = box.solve_box_qp_reference
    try:
        yield
    finally:
        box.solve_box_qp = solve


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--N", type=int, nargs="*", default=[50, 150, 300])
    ap.add_argument("--method", default="mpc_dynamic", help="mpc (eq. 19) or mpc_dynamic (eq. 20-21)")
    ap.add_argument("--ratio", type=float, default=1e5, help="alpha/beta")
    ap.add_argument("--quick", action="store_true", help="1 repetition of 2 s")
    args = ap.parse_args()
    if args.quick:
        args.reps, args.duration = 1, 2.0
    print(f"method {args.method}, alpha/beta = {args.ratio:g}, {args.reps} x {args.duration} s "
          f"({args.reps * int(round(args.duration / 0.01))} ticks per row)\n")
    print("| N | force form | obstacle QP | tick median [ms] | tick p99 [ms] | force p99 [ms] | "
          "obstacle p99 [ms] | non-optimal solves | max path error vs DAQP [m] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for N in args.N:
        ref = None
        rows = []
        for force_form, solver in COMBOS[::-1]:             # DAQP first: the reference path
            tf, to, paths, bad = [], [], [], 0
            for _ in range(args.reps):
                a, b, p, ev = run(N, force_form, solver, args.duration, args.method, args.ratio)
                tf.append(a), to.append(b), paths.append(p)
                bad += sum("continued" in e or "safe bound" in e or "radius MPC" in e for e in ev)
            tf, to = np.concatenate(tf), np.concatenate(to)
            if ref is None:
                ref = paths[0]
            err = max(np.abs(p - ref).max() for p in paths)
            tot = 1e3 * (tf + to)
            rows.append((N, force_form, solver, np.median(tot), np.percentile(tot, 99),
                         1e3 * np.percentile(tf, 99), 1e3 * np.percentile(to, 99), bad, err))
        for r in rows[::-1]:
            print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]:.2f} | {r[4]:.2f} | {r[5]:.2f} | {r[6]:.2f} | "
                  f"{r[7]} | {r[8]:.1e} |")


if __name__ == "__main__":
    main()
