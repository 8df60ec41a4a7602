"""Each smoothing method on the E1 (force) and E2 (obstacle) bound schedules: max rate, max jerk
and conservativeness violations at 1 ms resolution (constraint_smoother.conservativeness).

    .venv/bin/python benchmarks/smoother_methods.py [--duration-scale 1.0]

Schedules are read from config/e1_force.yaml and config/e2_obstacle.yaml (scenario.py).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from constraint_smoother.conservativeness import (force_violations, obstacle_violations,
                                                  rate_and_jerk)
from constraint_smoother.smoother import (METHODS, ConstraintSmoother, SmootherConfig, run_force,
                                          run_obstacles)
from smooth_constraint_control.scenario import NS, load_scenario


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", nargs="*", default=list(METHODS) + ["sphere"])
    args = ap.parse_args()
    e1 = load_scenario("e1_force.yaml")
    e2 = load_scenario("e2_obstacle.yaml")
    fs = e1.force_limits["contact_normal"]
    ft, fv = np.array(fs.times_ns) / NS, np.asarray(fs.values).reshape(-1, 1)
    ob = e2.obstacles[0]
    ot, oc = np.array(ob.schedule.times_ns) / NS, np.asarray(ob.schedule.values).reshape(-1, 1, 3)
    sides = np.array([-1.0, -1.0, 1.0])
    print(f"{'method':12s} | E1: max rate [N/s]  max jerk [N/s^3]  violations | "
          f"E2 (y axis): max rate [m/s]  max jerk [m/s^3]  violations | tick ms (median)")
    for m in args.methods:
        method, form = (m, "per_axis") if m != "sphere" else ("mpc_dynamic", "sphere")
        cfg = SmootherConfig(method=method, obstacle_formulation=form)
        s = ConstraintSmoother(cfg)
        t0 = time.perf_counter()
        fo = run_force(s, ("contact_normal",), ft, fv, e1.duration)
        t1 = time.perf_counter()
        oo = run_obstacles(s, ("obstacle_1",), ot, oc, e2.duration)
        t2 = time.perf_counter()
        fr, fj = rate_and_jerk(fo, e1.duration)
        fvio = force_violations(ft, fv[:, 0], fo, e1.duration)
        orr, oj = rate_and_jerk(oo, e2.duration, kind="obstacle")
        ovio = obstacle_violations(ot, oc[:, 0], oo, e2.duration,
                                   sides=None if form == "sphere" else sides,
                                   radius=0.05 if form == "sphere" else None)
        ms = 1e3 * ((t1 - t0) / len(fo) + (t2 - t1) / len(oo))
        print(f"{m:12s} | {fr:10.1f} {fj:14.3g} {fvio:8d} | {orr:10.3f} {oj:14.3g} {ovio:8d} | {ms:6.2f}")


if __name__ == "__main__":
    main()
