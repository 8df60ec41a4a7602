"""Faults of the running system over ROS, each with real node processes (``spawn``):

- constraint_smoother killed mid-run: the controller declares the smoothed obstacles stale within
  its ``bound_timeout`` (sim time), goes to the conservative behaviour (obstacle held still,
  radius inflated), no NaN command, the sim goes on; restarted: normal control again;
- whole_body_controller killed: the sim's watchdog engages and the safe hold keeps the arm still;
- the launcher (run.py) interrupted with SIGINT: every process stops, exit 130, a complete bag;
  killed with SIGKILL: its nodes go too (no orphan), the recorder still closes a complete bag;
- two systems on different ROS_DOMAIN_IDs at once: each bag holds exactly its own run.

The recorder's own SIGINT / SIGTERM / SIGKILL behaviour (complete bag, readable prefix) is tested
in test/test_recorder.py. The smoother test runs the controller with ``lockstep:=false`` (it
answers every state at once with what it holds), the way a real robot's controller would have
to; the sim stays in lockstep so the run's pace follows the controller on a loaded machine.
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import time
import subprocess

import numpy as np
import pytest

from conftest import REPO, stop_process, wait_for
from smooth_constraint_control.recording import metadata, readers, recovery
from smooth_constraint_control.contract import topics as contract
from smooth_constraint_control.contract.command_msgs import command_from_msg
from system_support import (NS, RUN, Participant, commands_by_stamp, diagnostic, header_stamps,
                            node_cmd, processes_mentioning, sim_time, stamp_ns)

SCENARIO = "e2_obstacle.yaml"
BOUND_TIMEOUT = 0.1  # whole_body_controller's default bound_timeout [sim s]
MPC_STEP = 0.01


@pytest.fixture
def participant():
    p = Participant("fault_observer")
    yield p
    p.close()


def _all_commands_finite(p: Participant) -> int:
    for msg in p.got[contract.EFFORT_COMMANDS]:
        command_from_msg(msg, 7)   # MessageError on NaN/inf or a wrong length
    return len(p.got[contract.EFFORT_COMMANDS])


def test_smoother_killed_then_restarted(spawn, tmp_path, participant):
    p = participant
    for topic in (contract.CLOCK, contract.CONTROLLER_DIAGNOSTICS, contract.EFFORT_COMMANDS,
                  contract.SMOOTHED_OBSTACLES):
        p.listen(topic)
    smoother_cmd = node_cmd("constraint_smoother", SCENARIO, tmp_path)
    smoother = spawn(smoother_cmd)
    spawn(node_cmd("whole_body_controller", SCENARIO, tmp_path, params=["lockstep:=false"]))
    sim = spawn(node_cmd("sim_bridge", SCENARIO, tmp_path, duration=60.0,
                         params=["command_timeout:=5.0"]))
    diags = p.got[contract.CONTROLLER_DIAGNOSTICS]

    def ok_since(t0):
        return [d for d in map(diagnostic, diags) if float(d["stamp"]) > t0 and d["level"] == 0]

    # normal control: fresh smoothed bounds, OK diagnostics
    # (and the observer has smoothed messages of its own: its subscriptions may match later)
    assert p.wait(lambda: sim_time(p) > 0.5 and ok_since(0.3) and p.got[contract.SMOOTHED_OBSTACLES],
                  120.0), [diagnostic(d) for d in diags[-3:]]
    # killed while its bounds are fresh: in real time on two loaded cores the smoother can fall
    # behind for a moment (docs/system.md, "Running it"), and the staleness asserted below must
    # be the kill's
    def fresh():
        got = p.got[contract.SMOOTHED_OBSTACLES]
        return bool(got) and stamp_ns(got[-1].header.stamp) / NS >= sim_time(p) - BOUND_TIMEOUT / 2
    assert p.wait(fresh, 60.0), "the smoother's bounds never fresh"
    t_kill = sim_time(p)
    stop_process(smoother, signal.SIGKILL)
    # what DDS delivered to us before the kill, taken (our executor may lag the controller's)
    count = -1
    while count != len(p.got[contract.SMOOTHED_OBSTACLES]):
        count = len(p.got[contract.SMOOTHED_OBSTACLES])
        time.sleep(0.3)
    last_smoothed = stamp_ns(p.got[contract.SMOOTHED_OBSTACLES][-1].header.stamp) / NS

    def stale():   # declared after the last bounds the smoother sent (under load the controller,
        # not waiting in this test, can also run ahead of a live smoother for a moment before)
        return [d for d in map(diagnostic, diags) if "smoothed obstacles stale" in d["message"]
                and float(d["stamp"]) > last_smoothed]
    assert p.wait(stale, 60.0), [diagnostic(d) for d in diags[-3:]]
    first = stale()[0]
    t_stale = float(first["stamp"])
    # declared within the timeout: at the first tick more than bound_timeout after the last bounds
    # (the diagnostics of a new issue go out at once); the controller's last message may be one
    # MPC step apart from ours (the kill can fall between the two deliveries)
    assert abs(t_stale - (last_smoothed + BOUND_TIMEOUT)) <= MPC_STEP + 0.002, (last_smoothed, t_stale)
    assert first["level"] == 2 and "held still" in first["message"] and "radius +0.05 m" in first["message"]
    assert first["status"] in ("solved", "solved_relaxed") or first["fallback"] != "none"
    # the sim goes on (the controller answers every state), still stale, commands finite
    assert p.wait(lambda: sim_time(p) > t_stale + 0.3, 60.0)
    assert sim.poll() is None and _all_commands_finite(p) > 0
    assert all(d["level"] == 2 for d in map(diagnostic, diags) if t_stale + 0.01 < float(d["stamp"]))
    assert t_kill < t_stale

    # restarted: new smoothed bounds, the controller back to OK
    t_restart = sim_time(p)
    spawn(smoother_cmd)
    assert p.wait(lambda: ok_since(t_restart), 120.0), [diagnostic(d) for d in diags[-3:]]
    back = ok_since(t_restart)[0]
    assert back["message"] == "ok" and back["status"] == "solved"
    assert _all_commands_finite(p) > 0 and sim.poll() is None


def test_controller_killed_the_sim_holds_the_arm(spawn, tmp_path, participant):
    p = participant
    for topic in (contract.CLOCK, contract.JOINT_STATES, contract.SIM_DIAGNOSTICS):
        p.listen(topic)
    spawn(node_cmd("constraint_smoother", SCENARIO, tmp_path))
    controller = spawn(node_cmd("whole_body_controller", SCENARIO, tmp_path))
    sim = spawn(node_cmd("sim_bridge", SCENARIO, tmp_path, duration=60.0,
                         params=["command_timeout:=0.3", "real_time_factor:=1.0"]))
    states = p.got[contract.JOINT_STATES]
    assert p.wait(lambda: sim_time(p) > 0.5, 120.0)
    stop_process(controller, signal.SIGKILL)
    sim_diags = p.got[contract.SIM_DIAGNOSTICS]

    def engaged():
        return [d for d in map(diagnostic, sim_diags) if d["watchdog"] == "engaged"]
    assert p.wait(engaged, 30.0)
    t_engaged = float(engaged()[0]["sim_time"])
    # the sim goes on, on the hold (waited for on /joint_states itself: its messages may arrive
    # after the /clock of the same step)
    assert p.wait(lambda: any(stamp_ns(m.header.stamp) / NS >= t_engaged + 0.5
                              for m in list(states)), 30.0)
    held = [(stamp_ns(m.header.stamp) / NS, np.array(m.position), np.array(m.velocity))
            for m in list(states)]
    at_engage = [s for s in held if s[0] >= t_engaged][0]
    later = [s for s in held if s[0] >= t_engaged + 0.5]
    assert later and sim.poll() is None
    q = np.array([s[1] for s in held if s[0] >= t_engaged])
    assert np.all(np.isfinite(q))
    # hold: tau = g(q) - D_h M(q) qd, i.e. qdd = -D_h qd: the arm stops within ~1/D_h = 50 ms
    assert np.abs(q - at_engage[1]).max() < 0.05
    assert np.abs(later[-1][2]).max() < 1e-2 * max(1.0, np.abs(at_engage[2]).max())
    last = diagnostic(sim_diags[-1])
    assert last["watchdog"] == "engaged" and int(last["hold_steps"]) > 0


def _run_cmd(bag, logs, duration, *extra):
    return [*RUN, "--scenario", SCENARIO, "--method", "mpc", "--duration", str(duration),
            "--bag", str(bag), "--logs", str(logs), *extra]


def _assert_complete_bag(bag):
    info = metadata.read_metadata_yaml(bag)       # metadata.yaml written: a closed bag
    assert recovery.scan_mcap(metadata.mcap_files(bag)[0]).complete
    by_mcap, by_rosbags = readers.read_mcap(bag), readers.read_rosbags(bag)
    assert readers.plain_by_topic(by_mcap) == readers.plain_by_topic(by_rosbags)
    assert info["message_count"] == sum(len(v) for v in by_mcap.values())
    return by_mcap


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
def test_launcher_stopped_mid_run_leaves_no_process_and_a_complete_bag(spawn, tmp_path, sig):
    bag, logs = tmp_path / "run", tmp_path / "logs"
    proc = spawn(_run_cmd(bag, logs, 30.0))
    assert wait_for(lambda: (logs / "sim_bridge.log").exists() and bag.exists()
                    and metadata.mcap_files(bag) and metadata.mcap_files(bag)[0].stat().st_size > 200_000,
                    120.0), proc.stdout.read() if proc.poll() is not None else "no bag growing"
    os.kill(proc.pid, sig)   # the launcher only (a terminal's Ctrl-C reaches only it too)
    rc = proc.wait(60)
    assert rc == (130 if sig == signal.SIGINT else -signal.SIGKILL)
    assert wait_for(lambda: processes_mentioning(str(logs)) == [], 30.0), processes_mentioning(str(logs))
    by_mcap = _assert_complete_bag(bag)
    # what was recorded is a clean lockstep prefix: one command per recorded state but the last
    # (SIGINT: the launcher stops the sim first); after SIGKILL every node gets SIGTERM at once,
    # and the controller's last command or two may die with it before reaching the recorder
    stamps = header_stamps(by_mcap[contract.JOINT_STATES])
    assert stamps == [k * 1_000_000 for k in range(len(stamps))] and len(stamps) > 10
    cmds = commands_by_stamp(by_mcap[contract.EFFORT_COMMANDS])
    answered = stamps[:-1] if sig == signal.SIGINT else stamps[:-3]
    assert all(len(cmds[t]) == 1 for t in answered), [t for t in answered if len(cmds[t]) != 1]
    assert all(len(v) == 1 for v in cmds.values()) and set(cmds) <= set(stamps)


def test_two_systems_on_different_domains_do_not_see_each_other(spawn, tmp_path):
    rng = random.SystemRandom()
    domains = rng.sample(range(110, 200), 2)       # outside conftest's 1..100
    runs = []
    for domain, duration in zip(domains, (0.3, 0.5)):
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain)}
        bag, logs = tmp_path / f"d{domain}", tmp_path / f"logs{domain}"
        runs.append((spawn(_run_cmd(bag, logs, duration), env=env), bag, logs, duration))
    for proc, bag, logs, duration in runs:
        out, _ = proc.communicate(timeout=300)
        assert proc.returncode == 0, out          # run.py checks its bag's counts too
        assert processes_mentioning(str(logs)) == []
        n = round(duration / 0.001)
        by_mcap = readers.read_mcap(bag)
        assert header_stamps(by_mcap[contract.JOINT_STATES]) == [k * 1_000_000 for k in range(n + 1)]
        assert len(by_mcap[contract.CLOCK]) == n + 1
        assert len(by_mcap[contract.OBSTACLE_PREVIEW]) == n // 10
        assert set(commands_by_stamp(by_mcap[contract.EFFORT_COMMANDS])) <= \
            {k * 1_000_000 for k in range(n + 1)}


def test_launcher_exits_nonzero_when_a_node_fails(spawn, tmp_path):
    """A node that cannot start (its scenario file is gone by the time it starts) -> every
    process stopped, exit 1, the reason; a parameter the launcher can check itself (the
    scenario's dt, its robot) is refused before any node starts."""
    logs = tmp_path / "logs"
    gone = tmp_path / "gone.yaml"
    shutil.copy(REPO / "config" / SCENARIO, gone)
    proc = spawn([*RUN, "--scenario", str(gone), "--duration", "0.1", "--logs", str(logs),
                  "--set", "controller.diagnostics_every=7"], stdout=subprocess.PIPE)
    # the launcher read the scenario (and wrote the nodes' parameter files) before they start
    assert wait_for(lambda: (logs / "whole_body_controller.log").exists(), 60.0)
    gone.unlink()
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 1, out
    assert "exited" in out or ": exit 1" in out, out       # the launcher names the node(s)
    assert processes_mentioning(str(logs)) == []
    failed = [p for p in logs.glob("*.log") if "cannot start:" in p.read_text()]
    assert failed and all(str(gone) in p.read_text() and "Traceback" not in p.read_text()
                          for p in failed), [p.read_text() for p in logs.glob("*.log")]
    proc = spawn([*RUN, "--scenario", SCENARIO, "--duration", "0.1", "--logs", str(tmp_path / "l3"),
                  "--set", "controller.robot_description_file=/nonexistent.urdf"],
                 stdout=subprocess.PIPE)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 1 and "the scenario's robot_description" in out, out
    assert len(out.strip().splitlines()) == 1, out
    assert not (tmp_path / "l3" / "whole_body_controller.log").exists()
    proc = spawn([*RUN, "--scenario", SCENARIO, "--duration", "0.1", "--logs", str(tmp_path / "l2"),
                  "--set", "controller.dt=-1.0"], stdout=subprocess.PIPE)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 1 and "the scenario's dt" in out and len(out.strip().splitlines()) == 1, out
    assert not (tmp_path / "l2" / "whole_body_controller.log").exists()
