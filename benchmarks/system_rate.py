"""The system's rate, every configuration side by side in one run (``make bench`` section
``system_rate``): E2 with ``mpc_dynamic``, interleaved over ``--repetitions`` rounds so that a
drifting load hits each alike; medians and the spread.

- lockstep real-time factor: the in-process loop; over ROS four processes with and without the
  recorder; the four nodes composed in one process (with the recorder);
- real-time mode (four processes, composed, and the four processes beside 1, 2 and 3 CPU hogs
  on ``e2_onto_tool.yaml``, the obstacle jumping onto the tool; with the recorder): the share of
  overrun steps and of safe-hold steps (the sim's final summary), the steps the sim bridged
  with the last command and those it held because none came (``command_reuse_steps``), the
  commands per step in the bag, the stale-bounds errors (the controller's log), the minimum
  distance from the arm to the real obstacle (from the bag, by the study's geometry) and the
  factor;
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
#: name: (layout, CPU hogs beside the run, scenario), with the recorder; a hog is one busy
#: Python process at normal priority: the load of other jobs on the 2 cores, which the sim, the
#: controller and the smoother (SCHED_FIFO 50 / 40 / 1) preempt and the recorder shares a core with
HOG_SCENARIO = "e2_onto_tool.yaml"
#: the hog rows run at least this long [sim s]: past the obstacle's jump at 3.8 s (a 3 s run
#: never meets the obstacle: its minimum distance says nothing)
HOG_DURATION = 4.6
REALTIME = {"four_processes": ("processes", 0, SCENARIO), "composed": ("composed", 0, SCENARIO),
            **{f"{n}_cpu_hog{'' if n == 1 else 's'}": ("processes", n, HOG_SCENARIO)
               for n in (0, 1, 2, 3)}}


@contextlib.contextmanager
def cpu_hog(n: int = 1):
    """``n`` busy processes (``while True: pass``) at normal priority while the block runs."""
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(int(n))]
    try:
        yield
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()


def ros_run(duration: float, layout: str = "processes", recorder: bool = True,
            mode: str = "lockstep", hogs: int = 0, scenario: str = SCENARIO) -> dict:
    from smooth_constraint_control.system.launcher import run_system
    with tempfile.TemporaryDirectory(prefix="system_rate_") as tmp:
        with cpu_hog(hogs):
            res = run_system(scenario, method=METHOD, bag=Path(tmp) / "bag" if recorder else None,
                             duration=duration, layout=layout, mode=mode,
                             log_dir=Path(tmp) / "logs")
        if not res.ok:
            raise RuntimeError(f"run failed: {res.returncodes} {res.problems}")
        sim_log = res.logs.get("sim_bridge") or res.logs["container"]
        summary = sim_summary(sim_log)
        controller_log = res.logs.get("whole_body_controller") or sim_log
        stale = Path(controller_log).read_text(errors="replace").count("stale (")
        steps = int(summary.get("step", round(duration * 1000)))
        out = {"real_time_factor": res.real_time_factor,
               "overrun_share": int(summary.get("overruns", 0)) / max(steps, 1),
               "hold_share": int(summary.get("hold_steps", 0)) / max(steps, 1),
               "reused_share": int(summary.get("reused_steps", 0)) / max(steps, 1),
               "expired_share": int(summary.get("expired_steps", 0)) / max(steps, 1),
               "stale_errors": stale}
        if recorder and mode == "realtime":
            out.update(bag_safety(Path(tmp) / "bag", scenario, duration, steps))
    return out


def bag_counts(bag: Path) -> dict[str, int]:
    """{topic: message count} from the bag's metadata.yaml."""
    from smooth_constraint_control.recording.metadata import read_metadata_yaml
    return {t["topic_metadata"]["name"]: int(t["message_count"])
            for t in read_metadata_yaml(bag)["topics_with_message_count"]}


def bag_safety(bag: Path, scenario_file: str, duration: float, steps: int) -> dict:
    """Commands per step and the minimum signed distance arm - real obstacle [m] of a run's bag
    (the study's series and geometry, on the run's own parameters)."""
    import numpy as np

    from smooth_constraint_control.study.analysis import obstacle_distance
    from smooth_constraint_control.study.series import from_bag
    from smooth_constraint_control.system.run_config import node_parameters, scenario_for_run
    counts = bag_counts(bag)
    scenario = scenario_for_run(scenario_file, duration)
    series = from_bag(bag, scenario, every_state=True)
    distance = obstacle_distance(series, scenario, node_parameters(scenario, None, METHOD,
                                                                   duration=duration))
    answered = np.isfinite(series.tau).all(axis=1)
    return {"commands_per_step": counts.get("/effort_controller/commands", 0) / max(steps, 1),
            "answered_share": float(answered.mean()),
            "recorded_state_share": len(series.t) / max(steps, 1),
            "min_obstacle_distance_mm": 1000.0 * float(np.nanmin(distance))}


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
        for name, (layout, hogs, scenario) in REALTIME.items():
            run_for = max(duration, HOG_DURATION) if scenario == HOG_SCENARIO else duration
            realtime[name].append(ros_run(run_for, layout, mode="realtime", hogs=hogs,
                                          scenario=scenario))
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
    lines += ["", f"Real time: E2 (`{SCENARIO}`), composed, and beside n CPU hogs "
              f"(`{HOG_SCENARIO}`, the obstacle jumping onto the tool at 3.8 s; runs of at "
              f"least {HOG_DURATION:g} s):", "",
              "| real-time mode, + recorder, median (min–max) | "
              + " | ".join(n.replace("_", " ") for n in names) + " |",
              "|---" * (len(names) + 1) + "|"]
    for key, fmt in (("real_time_factor", "{:.2f}"), ("overrun_share", "{:.1%}"),
                     ("hold_share", "{:.2%}"), ("reused_share", "{:.2%}"),
                     ("expired_share", "{:.2%}"), ("commands_per_step", "{:.4f}"), ("answered_share", "{:.2%}"), ("recorded_state_share", "{:.2%}"),
                     ("stale_errors", "{:.0f}"), ("min_obstacle_distance_mm", "{:+.1f}")):
        if any(key not in rt[n] for n in names):
            continue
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
