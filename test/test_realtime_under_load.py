"""Real time beside busy processes (#29): the system in real-time mode (four processes and the
recorder, ``e2_onto_tool.yaml``: the obstacle jumps towards the tool at 3.8 s) while three CPU
hogs (busy Python processes at normal priority) compete for the two cores. The sim (SCHED_FIFO
50), the controller (40) and the smoother (1) preempt them; a command that comes late is
bridged for at most ``command_reuse_steps``, then the sim holds. The arm never enters the real
obstacle: its minimum signed distance to it, computed from the bag by the study's geometry (coal,
on the recorded joint states and the scenario's schedule, not the controller's own numbers), is
not negative. Skipped where the host refuses SCHED_FIFO (the run would measure the host)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from conftest import fifo_permitted
from smooth_constraint_control.study.analysis import obstacle_distance
from smooth_constraint_control.study.series import from_bag
from smooth_constraint_control.system.launcher import run_system
from smooth_constraint_control.system.run_config import node_parameters, scenario_for_run

SCENARIO, METHOD, DURATION = "e2_onto_tool.yaml", "mpc_dynamic", 4.6


@pytest.mark.skipif(not fifo_permitted(), reason="SCHED_FIFO not permitted, or one CPU")
def test_real_time_beside_three_cpu_hogs_never_enters_the_obstacle(tmp_path):
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(3)]
    try:
        res = run_system(SCENARIO, method=METHOD, bag=tmp_path / "bag", duration=DURATION,
                         mode="realtime", log_dir=tmp_path / "logs")
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    assert res.ok, (res.returncodes, res.problems)
    scenario = scenario_for_run(SCENARIO, DURATION)
    series = from_bag(tmp_path / "bag", scenario, every_state=True)
    assert series.t[-1] >= DURATION - 0.01
    distance = obstacle_distance(series, scenario,
                                 node_parameters(scenario, None, METHOD, duration=DURATION))
    jump = series.t >= 3.8
    assert np.isfinite(distance[jump]).all()
    assert np.nanmin(distance) >= 0.0, f"{1000 * np.nanmin(distance):+.1f} mm"
