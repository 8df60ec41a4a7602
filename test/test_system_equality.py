"""The system over ROS equals the loop in one process: E2 (method mpc) past its jump at 3.8 s and
the smoother's answer to it (4.5 s) made by ``python -m smooth_constraint_control.system.run``
(four processes, lockstep) and recorded, and its first 3 s with the four nodes in one process
(``--layout composed``); the bag read
back with both readers (rosbags, and mcap + mcap_ros2); one command per tick, the tick labels,
/clock and /joint_states stamps exactly k·dt; the commanded torques equal
``closed_loop.run_in_process`` to max |Δτ| ≤ 1e-9 (measured: 0.0, bit-identical)."""

from __future__ import annotations

import numpy as np
import pytest

from smooth_constraint_control.recording import readers
from smooth_constraint_control.contract import topics as contract
from smooth_constraint_control.system.closed_loop import run_in_process
from smooth_constraint_control.contract.scenario_file import read_scenario_header
from system_support import RUN, NS, commands_by_stamp, header_stamps, processes_mentioning, real_time_factor

SCENARIO, METHOD = "e2_obstacle.yaml", "mpc"


@pytest.mark.parametrize("layout, duration", [("processes", 4.5), ("composed", 3.0)],
                         ids=["four_processes_4.5s", "composed_3s"])
def test_e2_over_ros_equals_in_process(spawn, tmp_path, record_property, layout, duration):
    bag, logs = tmp_path / "e2", tmp_path / "logs"
    extra = ["--layout", layout] + (["--duration", str(duration)] if duration else [])
    proc = spawn([*RUN, "--scenario", SCENARIO, "--method", METHOD, "--bag", str(bag),
                  "--logs", str(logs), *extra])
    out, _ = proc.communicate(timeout=900)
    assert proc.returncode == 0, out
    assert processes_mentioning(str(logs)) == []          # every node stopped
    rtf = real_time_factor(out)
    record_property("real_time_factor", rtf)

    scenario = read_scenario_header(SCENARIO)
    dt_ns = scenario.dt_ns
    n = round(duration * NS / dt_ns) if duration else scenario.n_steps
    ticks = [k * dt_ns for k in range(n)]
    checked = (contract.EFFORT_COMMANDS, contract.JOINT_STATES, contract.CLOCK)
    by_mcap, by_rosbags = readers.read_mcap(bag, checked), readers.read_rosbags(bag, checked)
    for topic in checked:
        assert readers.plain_by_topic({topic: by_mcap[topic]}) == \
            readers.plain_by_topic({topic: by_rosbags[topic]}), topic

    # the loop's bookkeeping: every state stamp and /clock once, k·dt for k = 0 … n (exact ns)
    assert header_stamps(by_mcap[contract.JOINT_STATES]) == ticks + [n * dt_ns]
    assert [readers.to_plain(m.clock) for _, m in by_rosbags[contract.CLOCK]] == \
        [{"sec": t // NS, "nanosec": t % NS} for t in ticks + [n * dt_ns]]
    # exactly one command per tick (0 missed, 0 duplicated), nothing else but the (unused)
    # answer to the final state
    for reader in (by_mcap, by_rosbags):
        cmds = commands_by_stamp(reader[contract.EFFORT_COMMANDS])
        assert all(len(cmds.get(t, [])) == 1 for t in ticks), \
            [t for t in ticks if len(cmds.get(t, [])) != 1][:10]
        assert set(cmds) - set(ticks) <= {n * dt_ns} and len(cmds.get(n * dt_ns, [])) <= 1
    tau_ros = np.array([cmds[t][0] for t in ticks])   # rosbags' (equal to mcap's, checked above)

    rec = run_in_process(SCENARIO, method=METHOD, duration=duration)
    assert len(rec.t) == n and np.array_equal(np.round(rec.t * NS).astype(np.int64), ticks)
    assert np.all(np.isfinite(rec.tau))
    dtau = float(np.abs(tau_ros - rec.tau).max())
    record_property("max_abs_dtau", dtau)
    print(f"\nE2 over ROS: real-time factor {rtf:.3f}, max |dtau| vs in-process {dtau:.3e} N m")
    assert dtau <= 1e-9
    # not a trivial equality: the torques move (sinusoid tracking and the obstacle jump)
    assert np.ptp(rec.tau, axis=0).max() > 1.0
