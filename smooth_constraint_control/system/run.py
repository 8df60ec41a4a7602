"""Run the system over ROS on the pip path (the command line of :mod:`.launcher`).

    python -m smooth_constraint_control.system.run --scenario e2_obstacle.yaml --method mpc_dynamic \\
        --bag /tmp/e2_run [--duration 4.3] [--mode realtime] [--progress] \\
        [--set smoother.alpha=1e5 --set controller.min_jerk_weight=0.0] \\
        [--layout processes|composed] [--view]

docs/system.md describes the whole procedure; the exit code is 0 if every node exited 0 and the
bag is complete, 1 if a node failed or the bag misses messages, 130 on Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import argparse
import signal
import sys
from typing import Sequence

from smooth_constraint_control.contract.errors import ConfigError

from .description import LAYOUTS
from .launcher import run_system
from .processes import RunError
from .run_config import MODES, parse_sets

def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="e2_obstacle.yaml", help="scenario YAML (config/ name or path)")
    parser.add_argument("--method", default=None, help="constraint_smoother method (none, mpc, mpc_dynamic, ...)")
    parser.add_argument("--bag", default=None, help="record to this rosbag2 folder")
    parser.add_argument("--duration", type=float, default=None,
                        help="run length [sim s] instead of the scenario's")
    parser.add_argument("--mode", default="lockstep", choices=MODES,
                        help="lockstep (deterministic, default) or realtime (free-running)")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.NAME=VALUE",
                        help="parameter override, SECTION in controller, smoother, sim")
    parser.add_argument("--record-param", action="append", default=[], metavar="NAME:=VALUE",
                        help="recorder parameter, e.g. compression:=zstd")
    parser.add_argument("--timeout", type=float, default=None, help="wall-clock limit [s]")
    parser.add_argument("--logs", default=None, help="folder for the nodes' logs")
    parser.add_argument("--progress", action="store_true", help="progress bar in sim seconds")
    parser.add_argument("--layout", default="processes", choices=sorted(LAYOUTS),
                        help="the processes: " + "; ".join(f"{k}: {v}" for k, v in LAYOUTS.items()))
    parser.add_argument("--composed", action="store_true", help="the same as --layout composed")
    parser.add_argument("--view", action="store_true",
                        help="open MuJoCo's viewer on the sim (the same as --set sim.viewer=true; "
                             "without a display: a warning, and the run goes on)")
    args = parser.parse_args(argv)

    def on_sigterm(_signum, _frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        sets = parse_sets(args.set + (["sim.viewer=true"] if args.view else []))
        result = run_system(args.scenario, method=args.method, bag=args.bag, sets=sets, timeout=args.timeout, log_dir=args.logs,
                            progress=args.progress, duration=args.duration, mode=args.mode,
                            recorder_params=args.record_param, composed=args.composed,
                            layout=args.layout)
    except KeyboardInterrupt:
        print("interrupted: every process stopped", file=sys.stderr)
        return 130
    except (ConfigError, RunError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGTERM, previous)
    for name, rc in result.returncodes.items():
        log = result.logs.get(name)
        print(f"{name}: exit {rc}" + (f" (log {log})" if log else ""))
    print(f"sim {result.sim_time:.3f} s in {result.wall_time:.1f} s wall: real-time factor "
          f"{result.real_time_factor:.3f}")
    for problem in result.problems:
        print(f"error: {problem}", file=sys.stderr)
    if result.bag:
        print(f"bag: {result.bag}")
    return 0 if result.ok else 1


if __name__ == "__main__":
    sys.exit(main())
