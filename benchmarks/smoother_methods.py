"""Each smoothing method on the E1 (force) and E2 (obstacle) bound schedules: max rate, max jerk
and conservativeness violations at 1 ms resolution (constraint_smoother.conservativeness), the
smoother alone in lockstep (no robot), as a markdown table.

    .venv/bin/python benchmarks/smoother_methods.py [--methods ...]

Schedules from config/e1_force.yaml and config/e2_obstacle.yaml (smooth_constraint_control.contract.scenario);
the smoother's parameters are config/smoother.yaml's (N_T = 1.5 s, α/β = 1e5, γ = 0.1 s²) except
where a row says otherwise. Rate: first differences at 1 ms; jerk: third differences at the MPC
grid (10 ms). A violation is a 1 ms instant where the bound is less conservative than the raw one
(E2: the smoothed sphere on the far side of the real one along an axis, robot sides (-1, -1, +1);
sphere rows: the smoothed sphere not containing the real one).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from constraint_smoother.conservativeness import force_violations, obstacle_violations, rate_and_jerk
from constraint_smoother.config import SmootherConfig
from constraint_smoother.smoother import ConstraintSmoother, run_force, run_obstacles
from smooth_constraint_control.contract.scenario import NS
from smooth_constraint_control.contract.scenario_file import load_scenario
from smooth_constraint_control.models.robot_model import load_robot_model

ROWS = {
    "none": {},
    "mpc": {"method": "mpc"},
    "mpc_dynamic": {"method": "mpc_dynamic"},
    "mpc_dynamic a/b=1e3": {"method": "mpc_dynamic", "alpha": 1e3},
    "sphere (mpc)": {"method": "mpc", "obstacle_formulation": "sphere"},
    "sphere (mpc_dynamic)": {"method": "mpc_dynamic", "obstacle_formulation": "sphere"},
    "linear_ramp": {"method": "linear_ramp"},
    "quintic": {"method": "quintic"},
    "ruckig": {"method": "ruckig"},
    "lowpass": {"method": "lowpass"},
}


def schedules():
    robot = load_robot_model()
    e1, e2 = load_scenario("e1_force.yaml", robot), load_scenario("e2_obstacle.yaml", robot)
    fs = e1.force_limits["contact_normal"]
    ob = e2.obstacles[0]
    return (e1, np.array(fs.times_ns) / NS, np.asarray(fs.values).reshape(-1, 1),
            e2, np.array(ob.schedule.times_ns) / NS, np.asarray(ob.schedule.values).reshape(-1, 1, 3),
            ob.radius)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", nargs="*", default=list(ROWS), help=f"rows, of {list(ROWS)}")
    args = ap.parse_args()
    e1, ft, fv, e2, ot, oc, radius = schedules()
    sides = np.array([-1.0, -1.0, 1.0])
    print("| method | E1 max rate [N/s] | E1 max jerk [N/s³] | E1 violations | E2 max rate [m/s] | "
          "E2 max jerk [m/s³] | E2 violations | tick median [ms] |")
    print("|---|---|---|---|---|---|---|---|")
    for name in args.methods:
        over = dict(ROWS[name])
        over.setdefault("method", "none")
        cfg = SmootherConfig(force_bound_ids=("contact_normal",), obstacle_ids=("obstacle_1",),
                             obstacle_radii=(radius,), obstacle_sides=tuple(sides), **over)
        sphere = cfg.obstacle_formulation == "sphere"
        s = ConstraintSmoother(cfg)
        ticks = []
        t0 = time.perf_counter()
        fo = run_force(s, ("contact_normal",), ft, fv, e1.duration)
        t1 = time.perf_counter()
        oo = run_obstacles(s, ("obstacle_1",), ot, oc, e2.duration)
        t2 = time.perf_counter()
        ticks = 1e3 * ((t1 - t0) / len(fo) + (t2 - t1) / len(oo))
        fr, fj = rate_and_jerk(fo, e1.duration)
        fvio = force_violations(ft, fv[:, 0], fo, e1.duration)
        orr, oj = rate_and_jerk(oo, e2.duration, kind="obstacle")
        ovio = obstacle_violations(ot, oc[:, 0], oo, e2.duration, sides=None if sphere else sides,
                                   radius=radius if sphere else None)
        print(f"| {name} | {fr:.4g} | {fj:.4g} | {fvio} | {orr:.4g} | {oj:.4g} | {ovio} | {ticks:.2f} |")


if __name__ == "__main__":
    main()
