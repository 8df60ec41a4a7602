"""sim_bridge over ROS: lockstep (/clock advances one step per command, never without one), the
/joint_states names and order of the URDF, previews on MPC steps, the watchdog engaging and
releasing, exit 0 at the scenario's end and on SIGINT, run-time parameter validation."""

from __future__ import annotations

import queue
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import rclpy
import yaml
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from conftest import REPO, stop_process, wait_for
from system_support import ThreadedParticipant
from smooth_constraint_control.contract.bound_msgs import time_from_msg
from smooth_constraint_control.contract.command_msgs import command_label, command_to_msg

SIM = str(Path(sys.executable).parent / "sim_bridge")
DT = 0.001


def _short_scenario(tmp_path: Path, duration: float) -> Path:
    doc = yaml.safe_load((REPO / "config" / "e2_obstacle.yaml").read_text())
    doc["duration"] = duration
    doc["schedules"]["obstacles"]["obstacle_1"][1]["t"] = duration / 2  # a jump inside the run
    doc["schedules"]["obstacles"]["obstacle_1"][2]["t"] = duration * 0.75
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


class Peer(ThreadedParticipant):
    """A stand-in controller in this process (own rclpy Context): records what sim_bridge publishes
    and answers /joint_states with commands labelled by their stamp."""

    def __init__(self):
        from diagnostic_msgs.msg import DiagnosticArray
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        from trajectory_msgs.msg import MultiDOFJointTrajectory

        super().__init__("test_peer")
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.clocks: list[float] = []
        self.states: queue.Queue = queue.Queue()
        self.previews: list[float] = []
        self.diags: list[dict] = []
        n = self.node
        n.create_subscription(Clock, "/clock", lambda m: self.clocks.append(time_from_msg(m.clock)), qos)
        n.create_subscription(JointState, "/joint_states", self.states.put, qos)
        n.create_subscription(MultiDOFJointTrajectory, "/constraints/obstacle_preview",
                              lambda m: self.previews.append(time_from_msg(m.header.stamp)), qos)
        n.create_subscription(DiagnosticArray, "/sim_bridge/diagnostics",
                              lambda m: self.diags.append({kv.key: kv.value for kv in m.status[0].values}),
                              qos)
        self.pub = n.create_publisher(Float64MultiArray, "/effort_controller/commands", qos)
        self.start()

    def next_state(self, timeout=20.0):
        return self.states.get(timeout=timeout)

    def answer(self, state, tau):
        self.pub.publish(command_to_msg(np.asarray(tau), time_from_msg(state.header.stamp)))



@pytest.fixture
def peer():
    p = Peer()
    try:
        yield p
    finally:
        p.close()


def _gravity(lwr):
    data = lwr.model.createData()
    return lambda state: pin.computeGeneralizedGravity(lwr.model, data, np.array(state.position))


def test_lockstep_clock_advances_one_step_per_command(lwr, tmp_path, spawn, peer):
    steps = 60
    proc = spawn([SIM, "--ros-args", "-p", f"scenario_file:={_short_scenario(tmp_path, steps * DT)}",
                  "-p", "command_timeout:=5.0"])
    g = _gravity(lwr)
    stamps = []
    first = None
    for k in range(steps):
        state = peer.next_state()
        first = first or state
        t = time_from_msg(state.header.stamp)
        stamps.append(t)
        assert list(state.name) == lwr.joint_names  # names and order of the URDF
        assert len(state.position) == len(state.velocity) == len(state.effort) == lwr.nv
        if k in (3, 40):  # withhold the answer: the sim must not move on by itself
            time.sleep(0.3)
            assert peer.states.empty() and max(peer.clocks) == pytest.approx(t, abs=1e-12)
        peer.answer(state, g(state))
    final = peer.next_state()
    stamps.append(time_from_msg(final.header.stamp))
    assert proc.wait(timeout=20) == 0  # stops by itself at the scenario's end
    assert stamps == pytest.approx([k * DT for k in range(steps + 1)], abs=1e-12)
    assert peer.clocks == pytest.approx(stamps, abs=1e-12)  # one /clock per step, in order
    assert peer.previews == pytest.approx([k * DT for k in range(0, steps, 10)], abs=1e-12)
    assert np.abs(np.array(final.position) - np.array(first.position)).max() < 1e-4  # held by g(q)
    assert peer.diags and peer.diags[-1]["watchdog_engagements"] == "0"
    assert peer.diags[-1]["hold_steps"] == "0" and peer.diags[-1]["stale_commands"] == "0"


def test_watchdog_engages_holds_and_releases_over_ros(lwr, tmp_path, spawn, peer):
    steps = 400
    proc = spawn([SIM, "--ros-args", "-p", f"scenario_file:={_short_scenario(tmp_path, steps * DT)}",
                  "-p", "command_timeout:=0.2", "-p", "real_time_factor:=1.0"])
    g = _gravity(lwr)
    for _ in range(50):  # the controller answers 50 steps, then falls silent
        state = peer.next_state()
        peer.answer(state, g(state))
    q_loss = np.array(state.position)
    assert wait_for(lambda: any(d["watchdog"] == "engaged" for d in peer.diags), 10.0)
    time.sleep(0.1)  # the sim keeps stepping on the safe hold
    latest = None
    while not peer.states.empty():
        latest = peer.states.get()
    assert time_from_msg(latest.header.stamp) > 51 * DT
    assert np.abs(np.array(latest.position) - q_loss).max() < 1e-3  # the hold keeps the arm still
    # the controller comes back: it answers whatever it receives until the run ends
    peer.answer(latest, g(latest))
    while proc.poll() is None:
        try:
            state = peer.next_state(timeout=0.5)
        except queue.Empty:
            continue
        peer.answer(state, g(state))
    assert proc.returncode == 0
    last = peer.diags[-1]
    assert last["watchdog"] == "ok" and last["watchdog_engagements"] == "1" and last["watchdog_releases"] == "1"
    assert 0 < int(last["hold_steps"]) < steps


def test_starts_with_no_arguments_waits_saying_for_what_and_stops_on_sigint(spawn):
    """Without a scenario file: the robot of its parameters alone (the LWR), until stopped; it
    waits for its peers as long as it takes (startup_timeout 0, far beyond the 30 s it once
    gave up after), saying what it waits for, and stops on SIGINT with exit 0."""
    proc = spawn([SIM])
    out = []
    reader = threading.Thread(target=lambda: out.extend(proc.stdout), daemon=True)
    reader.start()
    assert wait_for(lambda: any("scenario 'standalone'" in line and "until stopped" in line
                                and "kuka_lwr4plus" in line for line in out), 30.0), out
    assert wait_for(lambda: any("waiting for" in line and "/effort_controller/commands" in line
                                and "as long as it takes" in line for line in out), 30.0), out
    time.sleep(1.0)
    assert proc.poll() is None
    assert stop_process(proc, signal.SIGINT) == 0


@pytest.mark.parametrize("display, why", [(None, "no display"), (":87", "GLFW cannot open display")])
def test_the_viewer_without_a_display_is_one_line_and_the_sim_goes_on(spawn, display, why):
    """``viewer:=true`` (the launcher's --view) where no display is, or one that cannot be
    opened (a stale DISPLAY: GLFW's failure would end the process in the viewer's thread): one
    warning saying why, no window, and the sim runs on (here: waits for its peers) until
    SIGINT, exit 0."""
    import os
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    if display:
        env["DISPLAY"] = display
    proc = spawn([SIM, "--ros-args", "-p", "viewer:=true"], env=env)
    out = []
    reader = threading.Thread(target=lambda: out.extend(proc.stdout), daemon=True)
    reader.start()
    assert wait_for(lambda: any("waiting for" in line for line in out), 30.0), out
    warned = [line for line in out if "viewer:" in line]
    assert len(warned) == 1 and why in warned[0] and "runs without it" in warned[0], out
    assert proc.poll() is None
    assert stop_process(proc, signal.SIGINT) == 0


def test_bad_parameters_are_refused(tmp_path):
    from sim_bridge.node import SimBridgeNode

    ctx = Context()
    rclpy.init(context=ctx)
    node = None
    try:
        node = SimBridgeNode(context=ctx, parameter_overrides=[
            Parameter("scenario_file", value=str(_short_scenario(tmp_path, 0.05))),
            Parameter("startup_timeout", value=0.001), Parameter("real_time_factor", value=100.0)])
        for name, value, why in [("command_timeout", float("nan"), ""),
                                 ("hold_damping", 2000.0, "unstable at dt = 0.001"),
                                 ("command_timeout", -1.0, ""), ("real_time_factor", 0.0, ""),
                                 ("mode", "fast", "")]:
            res = node.set_parameters([Parameter(name, value=value)])[0]
            assert not res.successful and why in res.reason, (name, value)
        assert node.set_parameters([Parameter("command_timeout", value=0.25)])[0].successful
        assert node.watchdog.timeout == 0.25
        # no controller at all: the run goes on the safe hold and still ends
        assert node.finished.wait(20.0) and node.exit_code == 0
        assert node.world.hold_steps == node.scenario.n_steps and node.watchdog.engaged
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_bad_scenario_file_exits_with_a_clear_error(spawn, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\n")
    proc = spawn([SIM, "--ros-args", "-p", f"scenario_file:={bad}"])
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 1
    assert f"{bad}: duration: missing key" in out and "Traceback" not in out


def test_realtime_mode_runs_free_and_holds_without_commands(lwr, tmp_path, spawn, peer):
    """Realtime: step 0 awaits the first command (here 0.2 s late, four command timeouts: no
    safe hold at the start), then the clock advances without waiting; commands are applied while
    they come; when they stop, the watchdog's hold takes over after the timeout (its one
    engagement); the run ends with exit 0."""
    steps = 500
    proc = spawn([SIM, "--ros-args", "-p", f"scenario_file:={_short_scenario(tmp_path, steps * DT)}",
                  "-p", "mode:=realtime", "-p", "command_timeout:=0.05",
                  "-p", "accept_unlabelled_commands:=true"])
    g = _gravity(lwr)
    answered = 0
    while proc.poll() is None:
        try:
            state = peer.next_state(timeout=0.5)
        except queue.Empty:
            continue
        if time_from_msg(state.header.stamp) < 0.15:
            if answered == 0:
                time.sleep(0.2)
            peer.pub.publish(command_to_msg(g(state), None))  # unlabelled, like a plain client
            answered += 1
    assert proc.returncode == 0 and answered > 0
    assert wait_for(lambda: peer.diags and peer.diags[-1]["step"] == str(steps), 5.0)
    last = peer.diags[-1]
    assert last["mode"] == "realtime" and last["watchdog"] == "engaged"
    assert last["watchdog_engagements"] == "1" and 0 < int(last["hold_steps"]) < steps
    assert "overruns" in last
    assert peer.clocks[-1] == pytest.approx(steps * DT, abs=1e-12)


def test_realtime_a_lost_controller_s_last_torque_is_not_driven_on(lwr, tmp_path, spawn, peer):
    """Real time, the watchdog far away (command_timeout 5 s): the commander pushes joint 1
    (gravity + 2 N m) until t = 0.15 s, then falls silent. The last command is applied again
    for command_reuse_steps (5) steps, then the safe hold until the end: joint 1 slows down
    instead of being pushed on for the watchdog's 5 s (counted: reused 5, expired = the rest)."""
    steps = 400
    proc = spawn([SIM, "--ros-args", "-p", f"scenario_file:={_short_scenario(tmp_path, steps * DT)}",
                  "-p", "mode:=realtime", "-p", "command_timeout:=5.0",
                  "-p", "accept_unlabelled_commands:=true"])
    g = _gravity(lwr)
    push = np.array([2.0, 0, 0, 0, 0, 0, 0])
    speed = {}
    while proc.poll() is None:
        try:
            state = peer.next_state(timeout=0.5)
        except queue.Empty:
            continue
        t = time_from_msg(state.header.stamp)
        speed[round(t / DT)] = abs(state.velocity[0])
        if t < 0.15:
            peer.pub.publish(command_to_msg(g(state) + push, None))
    assert proc.returncode == 0
    assert wait_for(lambda: peer.diags and peer.diags[-1]["step"] == str(steps), 5.0)
    last = peer.diags[-1]
    assert last["watchdog_engagements"] == "0"
    assert int(last["reused_steps"]) >= 5 and int(last["expired_steps"]) >= 150
    assert last["velocity_guard_steps"] == "0" and int(last["hold_steps"]) == int(last["expired_steps"])
    k_stop = max(k for k in speed if k * DT < 0.15)
    late = [speed[k] for k in speed if k * DT > 0.3]
    assert speed[k_stop] > 0.05 and max(late) < 0.5 * speed[k_stop], (speed[k_stop], max(late))


def test_labelled_commands_beyond_the_limits_are_clamped_counted_and_guarded(lwr, tmp_path, spawn,
                                                                             peer):
    """A commander that knows the labels and asks 10^6 N m: MuJoCo clamps every command to the
    effort limits (counted, WARN), and once a joint is beyond velocity_guard x its limit the sim
    holds the arm (counted, ERROR) until every joint is below it again."""
    steps = 300
    proc = spawn([SIM, "--ros-args", "-p", f"scenario_file:={_short_scenario(tmp_path, steps * DT)}",
                  "-p", "command_timeout:=5.0", "-p", "diagnostics_period:=0.01"])
    g = _gravity(lwr)
    guard = 1.2
    ratios = []
    for k in range(steps):
        state = peer.next_state()
        ratios.append(np.max(np.abs(state.velocity) / lwr.limits.qd_max))
        peer.answer(state, np.full(7, 1e6) if k < 5 else g(state))
    assert proc.wait(timeout=30) == 0
    log = proc.stdout.read()
    last = peer.diags[-1]
    # the first one applied clamped; after it joint 7 is far beyond the guard (one step of full
    # effort), so the next four are replaced by the hold, never applied
    assert last["clamped_commands"] == "1" and "command clamped to the effort limits" in log
    assert int(last["velocity_guard_steps"]) > 0 and "velocity guard: joint" in log
    # on the hold the arm comes back below the guard and the commands drive it again
    assert ratios[1] > guard and ratios[-1] < guard
    assert int(last["velocity_guard_steps"]) < steps - 5


def test_commands_taken_as_bytes_read_as_the_messages_would_be(tmp_path):
    """The sim's raw command subscription: the controller's labelled bytes (CommandCodec) and any
    other command (deserialized) give the Command the message gives (command_from_msg), a NaN
    command an invalid one, undecodable bytes nothing (dropped, logged), never an exception."""
    from rclpy.serialization import serialize_message
    from sim_bridge.node import SimBridgeNode
    from smooth_constraint_control.node_support.command_codec import CommandCodec

    ctx = Context()
    rclpy.init(context=ctx)
    node = None
    try:
        node = SimBridgeNode(context=ctx, own_thread=False, parameter_overrides=[
            Parameter("scenario_file", value=str(_short_scenario(tmp_path, 0.05))),
            Parameter("startup_timeout", value=0.001)])
        codec = CommandCodec(7)
        tau = np.linspace(-3.0, 3.0, 7)
        bad = tau.copy()
        bad[2] = np.nan
        cases = [(codec.encode(tau, 0.012), (tau, 0.012, True)),
                 (codec.encode(bad, 0.013), (bad, 0.013, False)),
                 (serialize_message(command_to_msg(tau, None)), (tau, None, True)),
                 (serialize_message(command_to_msg(tau[:5], 0.014)), (tau[:5], 0.014, False))]
        for data, (want_tau, want_stamp, valid) in cases:
            if want_stamp is not None:     # as the label carries it (integer nanoseconds)
                want_stamp = command_label(command_to_msg(want_tau, want_stamp))
            node._on_command(data)
            got = node._inbox.get_nowait()
            assert got.tau.tobytes() == want_tau.tobytes() and got.stamp == want_stamp
            assert got.valid is valid and (valid or got.error)
        node._on_command(b"\x00\x01\x00\x00" + b"\xff" * 40)
        node._on_command(b"")
        assert node._inbox.empty()
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
