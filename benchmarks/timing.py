"""What every benchmark here reports the same way: median and p99 of samples, and the machine.

Samples are in seconds; :func:`stats` gives microseconds (``median_us``, ``p99_us``, ``n``), from
``smooth_constraint_control.study.metrics.TimingStats``. :func:`machine` records what makes absolute
numbers of a shared machine comparable: the load average (``os.getloadavg``), the core count and
a calibration (``np.eye(7)``: a fraction of a µs on an idle desktop; every small numpy or binding
call of a tick scales with it).
"""

from __future__ import annotations

import ast
import os
import platform
import re
import subprocess
import sys
import time
import timeit
from pathlib import Path


from smooth_constraint_control.study.metrics import TimingStats


def stats(samples) -> dict:
    """{median_us, p99_us, max_us, n} of samples in seconds (non-finite samples dropped)."""
    s = TimingStats.of(samples)
    return {"median_us": s.median * 1e6, "p99_us": s.p99 * 1e6, "max_us": s.max * 1e6, "n": s.count}


def ratio(a: dict, b: dict) -> dict:
    """a / b of the medians and of the p99s (stats dicts of the same run)."""
    return {"median": a["median_us"] / b["median_us"], "p99": a["p99_us"] / b["p99_us"]}


def calibration_us() -> float:
    """Best of 5 × 2000 ``np.eye(7)`` [µs]."""
    t = timeit.repeat("np.eye(7)", setup="import numpy as np", number=2000, repeat=5)
    return min(t) / 2000 * 1e6


def machine() -> dict:
    """Load average, cores, calibration and versions, at the time of the call."""
    import importlib
    out = {"loadavg": list(os.getloadavg()), "cpus": os.cpu_count(),
           "np_eye7_us": calibration_us(), "python": platform.python_version(),
           "executable": sys.executable, "time": time.strftime("%Y-%m-%d %H:%M:%S")}
    for name in ("numpy", "pinocchio", "osqp", "mujoco", "tsid", "qpsolvers"):
        try:
            out[name] = getattr(importlib.import_module(name), "__version__", "?")
        except Exception:  # noqa: BLE001 - not installed in this interpreter (the TSID venv)
            out[name] = None
    return out


def fmt(s: dict | None) -> str:
    """'median / p99' in µs, or '-'."""
    if not s:
        return "-"
    return f"{s['median_us']:.1f} / {s['p99_us']:.1f}"


SUMMARY = re.compile(r"finished at t = ([0-9.]+) s: (\{.*\})")


def sim_summary(log) -> dict:
    """The dict sim_bridge logs when the scenario finishes (sim_bridge/node.py ``_summary``)."""
    path = Path(log)
    text = path.read_text(errors="replace") if path.exists() else ""
    found = SUMMARY.findall(text)
    return ast.literal_eval(found[-1][1]) if found else {}


def stop_child(proc, timeout: float = 5.0) -> None:
    """SIGTERM a benchmark's helper process, SIGKILL it if it is still there after ``timeout`` s."""
    proc.terminate()
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
