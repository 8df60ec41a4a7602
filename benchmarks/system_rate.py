"""The system's rate, every configuration side by side in one run (``make bench`` section
``system_rate``): E2 with ``mpc_dynamic``, interleaved over ``--repetitions`` rounds so that a
drifting load hits each alike; medians and the spread.

- lockstep real-time factor: the in-process loop; over ROS four processes with and without the
  recorder; the four nodes composed in one process (with the recorder);
- real-time mode (four processes, also beside a CPU hog, and composed; with the recorder): the
  share of overrun steps and of safe-hold steps (the sim's final summary), the stale-bounds
  errors (the controller's log) and the factor;
- the floor: ``floor_loop.py``, a bare MuJoCo process and a lean Pinocchio + DAQP process in
  lockstep, with rclpy's ``SingleThreadedExecutor`` and with the package's receive loop; for the
  real-time mode ``timer_floor.py``, a bare 1 kHz Python loop with 0.5 ms of work per period (no
  ROS) under the sim's overrun rule: the host's own overrun share.

    .venv/bin/python benchmarks/system_rate.py [--duration 3] [--repetitions 3]

Every factor is sim seconds per wall second after start-up (over ROS from the first /clock to
the last, ``RunResult.real_time_factor``: the loop, not the end of the run after the final
state; in process minus a one-step run's set-up).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import floor_loop
import timer_floor
from timing import machine, sim_summary

SCENARIO, METHOD = "e2_obstacle.yaml", "mpc_dynamic"
FLOOR_BUSY = 0.5e-3   # [s] of work per 1 ms period in the real-time floor (timer_floor.py)
LOCKSTEP = {   # name: (layout, recorder)
    "four_processes": ("processes", True),
    "four_processes_no_recorder": ("processes", False),
    "composed": ("composed", True),
}
#: name: (layout, a CPU hog beside the run), with the recorder; the hog is one busy Python process
#: at normal priority: the load of another job on the 2 cores, which the sim and the smoother
#: (SCHED_FIFO 50 / 1) preempt and the controller and the recorder share a core with
REALTIME = {"four_processes": ("processes", False), "composed": ("composed", False),
            "four_processes_cpu_hog": ("processes", True)}


@contextlib.contextmanager
def cpu_hog(on: bool = True):
    """One busy process (``while True: pass``) at normal priority while the block runs."""
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if on else None
    try:
        yield
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()


def ros_run(duration: float, layout: str = "processes", recorder: bool = True,
            mode: str = "lockstep", hog: bool = False) -> dict:
    from smooth_constraint_control.system.launcher import run_system
    with tempfile.TemporaryDirectory(prefix="system_rate_") as tmp, cpu_hog(hog):
        res = run_system(SCENARIO, method=METHOD, bag=Path(tmp) / "bag" if recorder else None,
                         duration=duration, layout=layout, mode=mode,
                         log_dir=Path(tmp) / "logs")
        if not res.ok:
            raise RuntimeError(f"run failed: {res.returncodes} {res.problems}")
        sim_log = res.logs.get("sim_bridge") or res.logs["container"]
        summary = sim_summary(sim_log)
        controller_log = res.logs.get("whole_body_controller") or sim_log
        stale = Path(controller_log).read_text(errors="replace").count("stale (")
    steps = int(summary.get("step", round(duration * 1000)))
    return {"real_time_factor": res.real_time_factor,
            "overrun_share": int(summary.get("overruns", 0)) / max(steps, 1),
            "hold_share": int(summary.get("hold_steps", 0)) / max(steps, 1),
            "stale_errors": stale}


def in_process_rate(duration: float) -> float:
    from smooth_constraint_control.system.closed_loop import run_in_process
    run_in_process(SCENARIO, method=METHOD, duration=0.001)   # the process's one-time loads
    t0 = time.perf_counter()
    run_in_process(SCENARIO, method=METHOD, duration=0.001)   # the set-up of every run
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    run_in_process(SCENARIO, method=METHOD, duration=duration)
    return duration / max(time.perf_counter() - t0 - setup, 1e-9)


def _floor(loop: str, duration: float) -> float:
    r = floor_loop.measure(round(duration * 1000), loop)
    if "real_time_factor" not in r:
        raise RuntimeError(f"floor loop ({loop}): {r.get('result')}")
    return r["real_time_factor"]


def _spread(values: list) -> dict:
    return {"median": statistics.median(values), "min": min(values), "max": max(values),
            "values": values}


def measure(duration: float = 3.0, repetitions: int = 3) -> dict:
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 100)))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rates: dict[str, list[float]] = {"in_process": [], **{k: [] for k in LOCKSTEP},
                                      "floor_single_threaded": [], "floor_receive_loop": []}
    realtime: dict[str, list[dict]] = {k: [] for k in REALTIME}
    timer: list[float] = []
    start = machine()
    for _ in range(repetitions):
        rates["in_process"].append(in_process_rate(duration))
        for name, (layout, recorder) in LOCKSTEP.items():
            rates[name].append(ros_run(duration, layout, recorder)["real_time_factor"])
        for name, (layout, hog) in REALTIME.items():
            realtime[name].append(ros_run(duration, layout, mode="realtime", hog=hog))
        rates["floor_single_threaded"].append(_floor("single", duration))
        rates["floor_receive_loop"].append(_floor("waitset", duration))
        timer.append(timer_floor.measure(round(duration * 1000), FLOOR_BUSY)["overrun_share"])
    out = {"scenario": SCENARIO, "method": METHOD, "duration_s": duration,
           "repetitions": repetitions, "machine_start": start, "machine_end": machine(),
           "lockstep_real_time_factor": {k: _spread(v) for k, v in rates.items()},
           "realtime_mode": {name: {k: _spread([r[k] for r in runs]) for k in runs[0]}
                             for name, runs in realtime.items()},
           "realtime_floor_overrun_share": {**_spread(timer), "busy_ms": FLOOR_BUSY * 1e3}}
    return out


def table(r: dict) -> str:
    lines = [f"E2, `{r['method']}`, {r['duration_s']:g} sim s per run, median of "
             f"{r['repetitions']} (min–max), load {r['machine_start']['loadavg'][0]:.1f}–"
             f"{r['machine_end']['loadavg'][0]:.1f}:", "",
             "| lockstep configuration | real-time factor |", "|---|---|"]
    for name, v in r["lockstep_real_time_factor"].items():
        lines.append(f"| {name.replace('_', ' ')} | {v['median']:.2f} ({v['min']:.2f}–{v['max']:.2f}) |")
    rt = r["realtime_mode"]
    names = list(rt)
    lines += ["", "| real-time mode, + recorder, median (min–max) | "
              + " | ".join(n.replace("_", " ") for n in names) + " |",
              "|---" * (len(names) + 1) + "|"]
    for key, fmt in (("real_time_factor", "{:.2f}"), ("overrun_share", "{:.1%}"),
                     ("hold_share", "{:.2%}"), ("stale_errors", "{:.0f}")):
        cells = [f"{fmt.format(rt[n][key]['median'])} ({fmt.format(rt[n][key]['min'])}–"
                 f"{fmt.format(rt[n][key]['max'])})" for n in names]
        lines.append(f"| {key.replace('_', ' ')} | " + " | ".join(cells) + " |")
    f = r.get("realtime_floor_overrun_share")
    if f:
        lines += ["", f"Floor of the overrun share on this host: a bare 1 kHz Python loop with "
                      f"{f['busy_ms']:g} ms of work per period (`benchmarks/timer_floor.py`, "
                      f"SCHED_FIFO, no ROS): {f['median']:.2%} ({f['min']:.2%}–{f['max']:.2%})."]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3.0)
    ap.add_argument("--repetitions", type=int, default=3)
    ap.add_argument("--json", default=None, help="also write the results here")
    args = ap.parse_args(argv)
    r = measure(args.duration, args.repetitions)
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=1))
    print(table(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
