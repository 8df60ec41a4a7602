"""The real-time floor of this machine: a bare 1 kHz loop in one Python thread, no ROS, no
simulation, each period ``busy`` ms of NumPy work and then a sleep to the deadline, counted by the
sim's rule for an overrun (sim_bridge/sim_loop.py: a period whose work ends after its deadline; the
schedule restarts from then), under SCHED_FIFO when the host permits it and with the CPU
latency request held, as the sim's loop runs (``thread_priority``, ``cpu_dma_latency``).

    .venv/bin/python benchmarks/timer_floor.py [--steps 4000] [--busy 0.5] [--no-fifo]
        [--cpu-dma-latency US]   (-1: no request; default the sim's)

Where a bare loop overruns, the system's loop cannot do better: the share it prints is the floor
of the real-time mode's overrun share (``system_rate.py``'s table) on this host.
"""

from __future__ import annotations

import argparse
import json
import logging
import time

import numpy as np

from sim_bridge.config import SimBridgeConfig
from smooth_constraint_control.node_support.realtime import CpuLatency, RealtimePriority

#: the sim loop's own default priority and CPU latency request
PRIORITY = SimBridgeConfig.spec("thread_priority").default
CPU_LATENCY = SimBridgeConfig.spec("cpu_dma_latency").default


def measure(steps: int = 4000, busy: float = 0.5e-3, fifo: bool = True, period: float = 1e-3,
            cpu_latency: int = CPU_LATENCY) -> dict:
    """{"overrun_share", "late_max_ms", "fifo", "cpu_latency"}: ``steps`` periods of ``busy`` s
    of work (under the sim's own RealtimePriority and CpuLatency, at its defaults)."""
    a = np.ones(64)
    overruns, late = 0, 0.0
    logger = logging.getLogger("timer_floor")
    with RealtimePriority(PRIORITY if fifo else 0, logger) as priority, \
            CpuLatency(cpu_latency, logger) as request:
        deadline = time.monotonic()
        for _ in range(steps):
            t0 = time.monotonic()
            while time.monotonic() - t0 < busy:
                a.sum()
            deadline += period
            now = time.monotonic()
            if now > deadline:
                overruns += 1
                late = max(late, now - deadline)
                deadline = now
            else:
                while (left := deadline - time.monotonic()) > 0:
                    time.sleep(left)
        fifo, held = priority.applied, request.applied
    return {"overrun_share": overruns / steps, "late_max_ms": late * 1e3, "fifo": fifo,
            "cpu_latency": cpu_latency if held else None, "busy_ms": busy * 1e3, "steps": steps}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--busy", type=float, default=0.5, help="work per 1 ms period [ms]")
    ap.add_argument("--no-fifo", action="store_true")
    ap.add_argument("--cpu-dma-latency", type=int, default=CPU_LATENCY)
    args = ap.parse_args(argv)
    print(json.dumps(measure(args.steps, args.busy * 1e-3, not args.no_fifo,
                             cpu_latency=args.cpu_dma_latency)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
