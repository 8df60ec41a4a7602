"""Start the system N times with the real ``ros2 launch`` and check every bag (a by-hand check on
a machine with a Jazzy ``ros2``; CI has none, see docs/system.md "Two ways to run it").

    python scripts/launch_repeat.py [-n 20] [--duration 1.0] [--method mpc] [--layout composed]

Each launch: ``ros2 launch smooth_constraint_control bringup.launch.py scenario:=e2_obstacle.yaml
method:=M duration:=D bag:=<tmp>/run_k`` in its own ROS domain; it counts as complete when the
launch exits 0 and the bag has every message a lockstep run must have
(``system.bag_check.bag_problems``: one /clock, /joint_states, /contact_wrench per step, one
command per step, one preview and smoothed message per MPC step). Prints one line per launch and
the count; exit 0 if all were complete.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from smooth_constraint_control.system.bag_check import bag_problems
from smooth_constraint_control.system.description import resolve_layout
from smooth_constraint_control.system.run_config import scenario_for_run

SCENARIO = "e2_obstacle.yaml"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=20)
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--method", default="mpc")
    ap.add_argument("--layout", default="processes", help="the launch's layout:= (processes, "
                    "composed)")
    ap.add_argument("--composed", action="store_true", help="the same as --layout composed")
    ap.add_argument("--timeout", type=float, default=300.0)
    args = ap.parse_args(argv)
    layout = resolve_layout(args.layout, args.composed)
    if shutil.which("ros2") is None:
        print("no ros2 on PATH (source a Jazzy setup first)", file=sys.stderr)
        return 2
    scenario = scenario_for_run(SCENARIO, args.duration)
    complete = 0
    with tempfile.TemporaryDirectory(prefix="launch_repeat_") as tmp:
        for k in range(args.n):
            bag = Path(tmp) / f"run_{k}"
            env = dict(os.environ, ROS_DOMAIN_ID=str(150 + k % 50))
            cmd = ["ros2", "launch", "smooth_constraint_control", "bringup.launch.py",
                   f"scenario:={SCENARIO}", f"method:={args.method}", f"duration:={args.duration:g}",
                   f"bag:={bag}", f"layout:={layout}"]
            t0 = time.monotonic()
            try:
                proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=args.timeout)
                rc, tail = proc.returncode, (proc.stdout + proc.stderr)[-600:]
            except subprocess.TimeoutExpired:
                rc, tail = "timeout", ""
            problems = bag_problems(bag, scenario) if rc == 0 else [f"launch exit {rc}: {tail}"]
            complete += not problems
            print(f"launch {k + 1}/{args.n}: {'complete' if not problems else 'INCOMPLETE'} "
                  f"({time.monotonic() - t0:.1f} s){': ' + '; '.join(problems) if problems else ''}",
                  flush=True)
    print(f"{complete} of {args.n} launches complete (layout: {layout})")
    return 0 if complete == args.n else 1


if __name__ == "__main__":
    sys.exit(main())
