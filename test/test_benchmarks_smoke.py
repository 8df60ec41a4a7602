"""Each benchmark of benchmarks/ runs with few repetitions and returns well-formed numbers.

No timing is asserted (the machine is shared). What is checked besides the shapes: the floors
solve the controller's own QPs (OSQP_SOLVED on each), the saved QPProblem re-solves, the peers
that solve exactly (active-set back ends) find the controller's torque on the same states (an
independent check that the peers solve the same problem), and the aggregator writes a JSON whose
table names every section.
"""

from __future__ import annotations

import importlib
import json
import math
import sys

import pytest

from conftest import REPO
from controller_helpers import lwr
from whole_body_controller.config import ControllerConfig
from whole_body_controller.controller import WholeBodyController

sys.path.insert(0, str(REPO / "benchmarks"))


def _ok_stats(s: dict) -> None:
    assert s["n"] > 0
    assert 0 < s["median_us"] <= s["p99_us"] <= s["max_us"]


def test_controller_tick_with_floors(tmp_path):
    ct = importlib.import_module("controller_tick")
    qp = tmp_path / "qp.npz"
    out = ct.measure(15, save_qp=qp)
    for cfg in ("E2", "E1"):
        for part in ct.PARTS:
            _ok_stats(out[cfg][part])
        assert out[cfg]["fallbacks"] == 0 and out[cfg]["floor_failures"] == 0
    floors = importlib.import_module("floors")
    saved = floors.saved_qp(qp, repetitions=20)
    assert saved["status"] == ["solved"]
    assert saved["n"] == 17 and saved["m"] > 40
    _ok_stats(saved["cold"])
    _ok_stats(saved["warm"])


def test_peers_solve_the_same_problem():
    peers = importlib.import_module("peers")
    res = peers.compare(12, with_tsid=False, warmup=3)
    _ok_stats(res["ours"])
    assert res["ours_fallbacks"] == 0
    assert set(res["peers"]) | set(res["missing"]) >= {f"qpsolvers:{s}" for s in peers.QPSOLVERS}
    for name in ("ours:osqp", "qpsolvers:daqp", "qpsolvers:quadprog"):
        p = res["peers"][name]
        _ok_stats(p)
        assert p["failures"] == 0
        # obstacle rows inactive at the start: the same QP up to OSQP's tolerance
        assert p["max_abs_dtau"] < 1e-3, (name, p)
    if "ours:numpy" in res["peers"]:      # the compiled path is the default: its reference
        assert res["peers"]["ours:numpy"]["max_abs_dtau"] < 1e-9
    assert res["peers"]["ours:no_obstacle"]["failures"] == 0
    # the table says which path "ours" ran (an interpreter without numba: the NumPy reference)
    compiled = WholeBodyController(lwr(), ControllerConfig()).compiled is not None
    assert res["ours_path"] == ("compiled" if compiled else "NumPy")
    assert f"| ours (whole_body_controller, daqp; {res['ours_path']} path" in peers.table(res)
    assert "| ours:osqp |" in peers.table(res)


def test_peer_rows_against_the_controller_state():
    """The peer's obstacle row equals the controller's row of the same (closest) primitive."""
    import numpy as np
    peers = importlib.import_module("peers")
    from smooth_constraint_control.models.robot_model import load_robot_model
    from whole_body_controller.controller import WholeBodyController
    robot = load_robot_model(required_frames=["tool_tip"])
    cfg = peers.e2_config()
    obs = peers.e2_obstacle(robot)
    ctrl = WholeBodyController(robot, cfg)
    pb = peers.PeerProblem(robot, cfg, obs["obstacle_1"].radius)
    rng = np.random.default_rng(3)
    within = 0
    for _ in range(5):
        q = peers.Q0 + rng.uniform(-0.2, 0.2, 7)
        qd = rng.uniform(-0.5, 0.5, 7)
        ctrl.state.update(q, qd, {"obstacle_1": obs["obstacle_1"].centre}, {"obstacle_1": 0.05})
        pb.update(0.0, q, qd, obs["obstacle_1"])
        od = ctrl.state.obstacles["obstacle_1"]
        k = int(np.argmin(od.distance))
        if pb.distance > cfg.obstacle_activation_distance:
            # beyond every pair's reach: the broad phase's lower bound, the rows inactive
            assert od.distance[k] - 0.05 <= pb.distance + 1e-12 and not od.active.any()
            continue
        within += 1
        assert pb.distance == pytest.approx(od.distance[k] - 0.05, abs=1e-9)
        assert np.allclose(pb.C[-1, :7], od.jacobian[k], atol=1e-9)
        dt = cfg.obstacle_dt
        lo = (cfg.safety_distance - (od.distance[k] - 0.05) - od.velocity[k] * dt) * 2 / dt ** 2 \
            - od.bias[k]
        assert pb.lo[-1] == pytest.approx(lo, rel=1e-9, abs=1e-9)
        # equation of motion rows: M and -h of Pinocchio's RNEA (independent of both codes)
        import pinocchio as pin
        d = robot.model.createData()
        M = pin.crba(robot.model, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        assert np.allclose(pb.A[:, :7], M, atol=1e-9)
        assert np.allclose(-pb.b, pin.rnea(robot.model, d, q, qd, np.zeros(7)), atol=1e-9)
    assert within >= 3


def test_sim_step():
    sim = importlib.import_module("sim_step")
    out = sim.measure(20)
    for k in ("mj_step", "node_step", "node_step_serialized"):
        _ok_stats(out[k])
    assert out["contact_percent"] > 50


def test_bench_quick_writes_json(tmp_path, capsys):
    bench = importlib.import_module("bench")
    out = tmp_path / "bench.json"
    assert bench.main(["--quick", "--skip-ros", "--out", str(out), "--no-doc"]) == 0
    r = json.loads(out.read_text())
    assert len(r["machine_start"]["loadavg"]) == 3 and len(r["machine_end"]["loadavg"]) == 3
    for section in ("controller", "peers", "smoother", "sim", "closed_loop_in_process"):
        assert section in r and "error" not in r[section], (section, r.get(section))
    tick = r["smoother"]["smoother_tick"]
    assert tick["returncode"] == 0, tick["stderr"]
    assert tick["default"]["N=50"]["p99_ms"] > 0            # the default forms' row, parsed
    ip = r["closed_loop_in_process"]
    assert ip["steps"] == 500 and ip["real_time_factor"] > 0 and ip["controller_fallbacks"] == 0
    names = [t["target"] for t in r["targets"]]
    assert any("TSID" in n for n in names) and any("over ROS" in n for n in names)
    text = capsys.readouterr().out
    for needle in ("controller tick E2", "mj_step alone", "qpsolvers:daqp", "in process",
                   "benchmark target"):
        assert needle in text, needle


def test_sim_summary_parsing(tmp_path):
    """The sim's final log line (sim_bridge/node.py) is read back as the dict it printed."""
    timing = importlib.import_module("timing")
    log = tmp_path / "sim.log"
    summary = {"step": 8000, "sim_time": "8.000", "hold_steps": 0, "stale_commands": 2,
               "watchdog_engagements": 0, "overruns": 0}
    log.write_text(f"[INFO] [sim_bridge]: scenario 'e2_obstacle' finished at t = 8.000 s: "
                   f"{summary}\n")
    assert timing.sim_summary(log) == summary
    assert timing.sim_summary(tmp_path / "missing.log") == {}
    assert math.isfinite(float(timing.sim_summary(log)["sim_time"]))


def test_floor_loop_runs_both_loops():
    """The bare two-process lockstep (benchmarks/floor_loop.py) steps every step with either loop."""
    floor = importlib.import_module("floor_loop")
    for loop in ("single", "waitset"):
        out = floor.measure(200, loop)
        assert out.get("steps") == 200 and out["real_time_factor"] > 0, out


def test_timer_floor_counts_overruns_by_the_sims_rule():
    """benchmarks/timer_floor.py: work shorter than the period fits (the count is a share in
    [0, 1]); work longer than the period overruns every period; the scheduler is put back."""
    tf = importlib.import_module("timer_floor")
    import os
    before = os.sched_getscheduler(0)
    fits = tf.measure(50, busy=0.1e-3)
    assert 0.0 <= fits["overrun_share"] <= 1.0 and fits["steps"] == 50
    assert tf.measure(20, busy=2e-3)["overrun_share"] == 1.0
    assert os.sched_getscheduler(0) == before


def test_executor_roundtrip_measures_the_single_threaded_hop():
    """benchmarks/executor_roundtrip.py: the echo with rclpy's SingleThreadedExecutor answers
    every ping (the numbers are well formed); the EventsExecutor row is reported either way
    (here it gets no reply: docs/bench.md), and its echo process is stopped."""
    er = importlib.import_module("executor_roundtrip")
    single = er.measure("single", 20)
    assert single["replies"] == 20
    assert 0 < single["median_us"] <= single["p99_us"]
    events = er.measure("events", 5, timeout=1.0)
    assert events["executor"] == "events" and ("median_us" in events or "no reply" in events["result"])
