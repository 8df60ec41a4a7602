"""The lockstep system's real-time factor, side by side in one run: the in-process loop, the four
processes over ROS and the four nodes composed in one process, E2 with the recorder, interleaved
over ``--repetitions`` rounds (so drifting load hits each alike); medians and the spread.

    .venv/bin/python benchmarks/system_rate.py [--duration 3] [--repetitions 3] [--method mpc_dynamic]

The factor is sim seconds per wall second from the first /clock to the sim's exit (start-up
excluded), as ``RunResult.real_time_factor``; the in-process one is the loop's, set-up excluded.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

from timing import machine

SCENARIO = "e2_obstacle.yaml"


def ros_rate(method: str, duration: float, composed: bool) -> float:
    from smooth_constraint_control.system.launcher import run_system
    with tempfile.TemporaryDirectory(prefix="system_rate_") as tmp:
        res = run_system(SCENARIO, method=method, bag=Path(tmp) / "bag", duration=duration,
                         composed=composed)
        if not res.ok:
            raise RuntimeError(f"run failed: {res.returncodes} {res.problems}")
        return res.real_time_factor


def in_process_rate(method: str, duration: float) -> float:
    """The loop's factor: its wall time minus that of a one-step run (the set-up), as bench.py."""
    from smooth_constraint_control.system.closed_loop import run_in_process
    t0 = time.perf_counter()
    run_in_process(SCENARIO, method=method, duration=0.001)
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    run_in_process(SCENARIO, method=method, duration=duration)
    return duration / max(time.perf_counter() - t0 - setup, 1e-9)


def measure(method: str = "mpc_dynamic", duration: float = 3.0, repetitions: int = 3) -> dict:
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 100)))
    kinds = {"in_process": lambda: in_process_rate(method, duration),
             "four_processes": lambda: ros_rate(method, duration, False),
             "composed": lambda: ros_rate(method, duration, True)}
    got: dict[str, list[float]] = {k: [] for k in kinds}
    start = machine()
    for _ in range(repetitions):
        for name, fn in kinds.items():
            got[name].append(fn())
    out = {"scenario": SCENARIO, "method": method, "duration_s": duration,
           "repetitions": repetitions, "machine_start": start, "machine_end": machine()}
    for name, values in got.items():
        out[name] = {"median": statistics.median(values), "min": min(values), "max": max(values),
                     "values": values}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3.0)
    ap.add_argument("--repetitions", type=int, default=3)
    ap.add_argument("--method", default="mpc_dynamic")
    args = ap.parse_args(argv)
    r = measure(args.method, args.duration, args.repetitions)
    print(json.dumps(r, indent=1))
    for name in ("in_process", "four_processes", "composed"):
        v = r[name]
        print(f"{name:15s} real-time factor median {v['median']:.3f} (min {v['min']:.3f}, "
              f"max {v['max']:.3f})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
