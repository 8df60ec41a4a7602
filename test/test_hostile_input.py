"""Hostile and careless ROS clients against the running nodes (docs/system.md, "Reliability and security").

Every case is sent by a real second participant (:class:`Intruder`: its own rclpy context, in this
process) to node processes started with ``spawn``; each test asserts the refusal (log line or
diagnostic), the node alive, every command of the controller finite and within the effort limits,
and, where the case could move the arm, the arm's velocity within its limits:

- a running lockstep system: a preview stamped 0.9 s ahead (it must not lock the on-time previews
  out: the run reaches its end), unlabelled commands of 10^6 N m and of zero, /joint_states at
  10^6 rad/s, a second publisher of /constraints/smoothed_obstacles;
- the controller alone: absurd states, an obstacle inside the robot, two publishers of its
  bounds, live parameters refused exactly as at start-up (success means applied);
- the smoother alone: a force limit of 1e300 N, a burst of 100 000-point previews (refused
  before decoding; the parameter service still answers);
- every node on SIGINT, SIGTERM and two SIGINTs 50 ms apart: exit 0, no traceback.

Bags that are damaged, empty or garbage: test/test_bag_damage.py.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters  # noqa: E402
from rclpy.parameter import Parameter, parameter_value_to_python  # noqa: E402

from conftest import stop_process, wait_for  # noqa: E402
from controller_helpers import joint_state  # noqa: E402
from smooth_constraint_control.contract import topics  # noqa: E402
from smooth_constraint_control.contract.bound_msgs import (force_preview_to_msg,  # noqa: E402
                                                           obstacle_preview_to_msg,
                                                           smoothed_obstacles_to_msg)
from smooth_constraint_control.contract.bounds import (ForceLimitPreview,  # noqa: E402
                                                       ObstaclePreview, SmoothedObstacles)
from smooth_constraint_control.contract.command_msgs import command_label, command_to_msg  # noqa: E402
from smooth_constraint_control.models.robot_model import load_robot_model  # noqa: E402
from system_support import (GOLDEN, NS, Participant, diagnostic, node_cmd, sim_time,  # noqa: E402
                            stamp_ns)

SCENARIO = "e2_obstacle.yaml"
BIN = Path(sys.executable).parent
Q0 = np.array([0.0, -0.6, 0.0, 1.5, 0.0, -1.0416, 0.0])   # the scenarios' q0


@pytest.fixture(scope="module")
def robot():
    return load_robot_model(required_frames=["tool_tip"])


class Intruder(Participant):
    """A participant of the domain that publishes what it likes and calls the nodes' parameter
    services."""

    def call(self, node: str, srv, name: str, request, timeout: float = 30.0):
        client = self.node.create_client(srv, f"/{node}/{name}")
        try:
            assert client.wait_for_service(timeout_sec=timeout), f"/{node}/{name} never appeared"
            future = client.call_async(request)
            assert wait_for(future.done, timeout), f"/{node}/{name} did not answer"
            return future.result()
        finally:
            self.node.destroy_client(client)

    def set(self, node: str, name: str, value):
        req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        return self.call(node, SetParameters, "set_parameters", req).results[0]

    def get(self, node: str, name: str):
        values = self.call(node, GetParameters, "get_parameters",
                           GetParameters.Request(names=[name])).values
        return parameter_value_to_python(values[0])

    def describe(self, node: str, name: str):
        return self.call(node, DescribeParameters, "describe_parameters",
                         DescribeParameters.Request(names=[name])).descriptors[0]


def diagnostics(p: Participant, topic: str) -> list[dict]:
    return [diagnostic(m) for m in list(p.got[topic])]


def errors_mentioning(p: Participant, topic: str, text: str) -> list[dict]:
    return [d for d in diagnostics(p, topic) if d["level"] == 2 and text in d["message"]]


def labelled_commands(p: Participant) -> list[np.ndarray]:
    """The commands on /effort_controller/commands with a label (the controller's answers; the
    intruder's own unlabelled ones are received too)."""
    return [np.array(m.data[:7]) for m in list(p.got[topics.EFFORT_COMMANDS])
            if command_label(m) is not None]


def assert_commands_safe(p: Participant, robot) -> int:
    cmds = labelled_commands(p)
    assert cmds, "no command of the controller"
    tau = np.array(cmds)
    assert np.all(np.isfinite(tau))
    assert np.all(np.abs(tau) <= robot.limits.tau_max * (1 + 1e-9))
    return len(cmds)


def test_a_hostile_participant_in_a_lockstep_system(spawn, tmp_path, robot):
    duration = 2.5   # [sim s] the attack lasts a few wall seconds: the nodes look at the graph every 1 s
    with Intruder("intruder") as p:
        for topic in (topics.CLOCK, topics.JOINT_STATES, topics.EFFORT_COMMANDS,
                      topics.SIM_DIAGNOSTICS, topics.CONTROLLER_DIAGNOSTICS):
            # every command and state is counted below: a history of the whole run (≈ 3 000 at
            # 1 kHz, more with the intruder's own), not 1 s of it, so a listener thread behind on
            # a loaded machine loses none (it once held 879 of 881 with 1 000)
            p.listen(topic, depth=20000)
        for topic in (topics.OBSTACLE_PREVIEW, topics.JOINT_STATES, topics.SMOOTHED_OBSTACLES):
            p.publisher(topic)
        smoother = spawn(node_cmd("constraint_smoother", SCENARIO, tmp_path))
        controller = spawn(node_cmd("whole_body_controller", SCENARIO, tmp_path))
        sim = spawn(node_cmd("sim_bridge", SCENARIO, tmp_path, duration=duration))
        assert p.wait(lambda: sim_time(p) >= 0.2, 120.0), "the system did not start"
        # the intruder commands the arm only once the controller does (its first command must
        # reach the sim: the sim starts on any command publisher)
        # (and hears the sim and the controller: its own publishers count too)
        assert p.wait_matched({topics.EFFORT_COMMANDS: 1, topics.OBSTACLE_PREVIEW: 1,
                               topics.SMOOTHED_OBSTACLES: 1, topics.JOINT_STATES: 1},
                              {topics.EFFORT_COMMANDS: 2, topics.JOINT_STATES: 2}, timeout=60.0)

        # a preview stamped 0.9 s ahead, the obstacle somewhere else: refused, and the sim's own
        # previews go on being taken (the run reaches its end)
        now = sim_time(p)
        far = np.array([0.6, -0.6, 0.6])
        p.publisher(topics.OBSTACLE_PREVIEW).publish(obstacle_preview_to_msg(
            ObstaclePreview(now + 0.9, ("obstacle_1",), [0.0, 0.5], np.stack([far, far])[:, None])))
        rogue = SmoothedObstacles(0.0, ("obstacle_1",), np.array([0.0]),
                                  robot.frame_position(Q0, "tool_tip")[None, None],
                                  np.zeros((1, 1, 3)), np.zeros((1, 1, 3)))
        names = robot.joint_names
        # one absurd state and one rogue bound at once, whatever the loop below manages: on a
        # loaded machine the matching above can take most of the run, and the loop then ran
        # once or not at all (the controller, which diagnoses every state, then had none to
        # diagnose: seen once in a whole-suite run)
        p.publisher(topics.JOINT_STATES).publish(joint_state(now, names, Q0, np.full(7, 1e6)))
        p.publisher(topics.SMOOTHED_OBSTACLES).publish(smoothed_obstacles_to_msg(rogue))
        k = 0
        while sim.poll() is None and sim_time(p) < duration - 0.3:
            t = sim_time(p)
            p.publisher(topics.EFFORT_COMMANDS).publish(command_to_msg(np.full(7, 1e6), None))
            p.publisher(topics.EFFORT_COMMANDS).publish(command_to_msg(np.zeros(7), None))
            if k % 5 == 0:
                p.publisher(topics.JOINT_STATES).publish(joint_state(t, names, Q0, np.full(7, 1e6)))
                p.publisher(topics.SMOOTHED_OBSTACLES).publish(smoothed_obstacles_to_msg(rogue))
            k += 1
            time.sleep(0.005)
        assert sim.wait(120.0) == 0, sim.stdout.read()
        assert sim_time(p) == pytest.approx(duration), "the run did not reach its end"
        codes = {name: stop_process(proc) for name, proc in
                 (("smoother", smoother), ("controller", controller))}
        logs = {name: proc.stdout.read() for name, proc in
                (("smoother", smoother), ("controller", controller), ("sim", sim))}
        for name, text in logs.items():      # kept for a look after a failure
            (tmp_path / f"{name}.log").write_text(text)
        assert codes == {"smoother": 0, "controller": 0}, logs

        assert "is ahead of sim time" in logs["smoother"] and "future_tolerance" in logs["smoother"]
        assert "Traceback" not in "".join(logs.values())
        # the sim: the intruder's commands refused and counted, never clamped (none was applied),
        # and two publishers of its command topic an ERROR
        last = diagnostics(p, topics.SIM_DIAGNOSTICS)[-1]
        assert int(last["unlabelled_commands"]) >= k and int(last["clamped_commands"]) == 0
        assert int(last["velocity_guard_steps"]) == 0
        assert errors_mentioning(p, topics.SIM_DIAGNOSTICS, f"publishers on {topics.EFFORT_COMMANDS}")
        # the controller: the absurd states and the second bounds publisher are ERRORs
        assert errors_mentioning(p, topics.CONTROLLER_DIAGNOSTICS, "velocity 1e+06 rad/s beyond")
        assert errors_mentioning(p, topics.CONTROLLER_DIAGNOSTICS,
                                 f"publishers on {topics.SMOOTHED_OBSTACLES}")
        # the commands and states from the start of the attack on (matched before). The sim's
        # lockstep took one labelled command per step (it reached its end), but this listener,
        # one Python thread beside the intruder's loop, missed a few of them while the whole
        # suite loaded the machine (8 of 1099 once, 2 of 881 once; none when run alone): at
        # least 98 % heard, and every one heard is checked
        attack = [m for m in list(p.got[topics.EFFORT_COMMANDS])
                  if (command_label(m) or -1.0) >= now]
        assert len(attack) >= 0.98 * ((duration - now) / 0.001 - 1)
        assert assert_commands_safe(p, robot) >= len(attack)
        sim_states = [m for m in list(p.got[topics.JOINT_STATES]) if max(m.velocity) < 1e5
                      and stamp_ns(m.header.stamp) >= now * NS - 1]
        qd = np.abs([m.velocity for m in sim_states])
        assert len(sim_states) >= (duration - now) / 0.001 and np.all(qd <= robot.limits.qd_max)


def test_the_controller_alone_refuses_absurd_input_and_bad_live_parameters(spawn, tmp_path, robot):
    names = robot.joint_names
    with Intruder("intruder") as p, Intruder("second_smoother") as second:
        for topic in (topics.EFFORT_COMMANDS, topics.CONTROLLER_DIAGNOSTICS):
            p.listen(topic)
        proc = spawn(node_cmd("whole_body_controller", SCENARIO, tmp_path,
                              params=["lockstep:=false", "diagnostics_every:=1"]))
        states = p.publisher(topics.JOINT_STATES)
        assert p.wait_matched({topics.JOINT_STATES: 1}, {topics.EFFORT_COMMANDS: 1}, 60.0)

        def answer(t, q, qd):
            """Publish a state, return the command labelled with its stamp."""
            states.publish(joint_state(t, names, q, qd))
            got = p.wait(lambda: [m for m in p.got[topics.EFFORT_COMMANDS]
                                  if command_label(m) == pytest.approx(t, abs=1e-9)], 30.0)
            assert got, f"no answer to the state at {t}"
            return np.array(got[0].data[:7])

        answer(0.001, Q0, np.zeros(7))
        cases = {"velocity": (Q0, np.full(7, 1e6)),                 # finite but absurd
                 "position": (Q0 + np.array([0, 0, 0, 3.0, 0, 0, 0]), np.zeros(7))}
        for k, (what, (q, qd)) in enumerate(cases.items()):
            tau = answer(0.002 + 0.001 * k, q, qd)
            assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= robot.limits.tau_max)
            assert p.wait(lambda: errors_mentioning(p, topics.CONTROLLER_DIAGNOSTICS,
                                                    f"{what} "), 10.0), what
        # an obstacle inside the robot (at the tool), from a first and then a second publisher
        inside = SmoothedObstacles(0.004, ("obstacle_1",), np.array([0.0]),
                                   robot.frame_position(Q0, "tool_tip")[None, None],
                                   np.zeros((1, 1, 3)), np.zeros((1, 1, 3)))
        bounds = p.publisher(topics.SMOOTHED_OBSTACLES)
        assert p.wait_matched({topics.SMOOTHED_OBSTACLES: 1}, timeout=30.0)
        bounds.publish(smoothed_obstacles_to_msg(inside))
        time.sleep(0.2)
        answer(0.005, Q0, np.zeros(7))
        assert p.wait(lambda: errors_mentioning(p, topics.CONTROLLER_DIAGNOSTICS,
                                                "obstacle inside the robot"), 10.0)
        second.publisher(topics.SMOOTHED_OBSTACLES)
        for k in range(40):   # the graph is looked at every second
            answer(0.006 + 0.001 * k, Q0, np.zeros(7))
            if errors_mentioning(p, topics.CONTROLLER_DIAGNOSTICS,
                                 f"2 publishers on {topics.SMOOTHED_OBSTACLES}"):
                break
            time.sleep(0.1)
        assert errors_mentioning(p, topics.CONTROLLER_DIAGNOSTICS,
                                 f"2 publishers on {topics.SMOOTHED_OBSTACLES}")

        node = "whole_body_controller"
        refused = {"kp_position": 1e12, "sinusoid_amplitude": 1e6, "lockstep": True,
                   "sinusoid_axis": [math.nan, 1.0, 0.0], "sinusoid_centre": [1.0, 2.0],
                   "qp_solver": "osqp"}
        for name, value in refused.items():
            before = p.get(node, name)
            res = p.set(node, name, value)
            assert not res.successful and name in res.reason, (name, res.reason)
            assert p.get(node, name) == before, name        # nothing applied
        for name in ("qp_solver", "lockstep", "sinusoid_axis"):
            assert p.describe(node, name).read_only, name
        assert not p.describe(node, "kp_position").read_only
        assert p.set(node, "kp_position", 300.0).successful
        assert p.get(node, "kp_position") == 300.0
        assert_commands_safe(p, robot)
        assert proc.poll() is None
        assert stop_process(proc) == 0
        assert "Traceback" not in proc.stdout.read()


def test_the_smoother_alone_refuses_absurd_and_huge_previews(spawn, tmp_path):
    from test_smoother_ros import Peer, scenario_file
    scenario = scenario_file(tmp_path)          # a force bound and an obstacle, horizon 0.3 s
    proc = spawn([str(BIN / "constraint_smoother"), "--ros-args", "-p", "use_sim_time:=true",
                  "-p", f"scenario_file:={scenario}"])
    ids_f, ids_o = ("contact_normal",), ("obstacle_1",)
    centre = np.array([0.5, 0.3, 0.2])

    def good(t):
        return (ForceLimitPreview(t, ids_f, [0.0, 0.3], [[40.0], [40.0]]),
                ObstaclePreview(t, ids_o, [0.0, 0.3], np.stack([centre, centre])[:, None]))

    with Peer() as peer:
        assert peer.connected(), "the smoother did not appear"
        f, o = good(0.0)
        peer.tick(0.0, force_preview_to_msg(f), obstacle_preview_to_msg(o))
        assert wait_for(lambda: 0.0 in peer.force and 0.0 in peer.obst, 20.0)
        # 1e300 N: refused, the step answered from the last good preview
        huge = ForceLimitPreview(0.01, ids_f, [0.0, 0.3], [[1e300], [1e300]])
        peer.tick(0.01, force_preview_to_msg(huge))
        assert wait_for(lambda: 0.01 in peer.force, 20.0)
        assert float(peer.force[0.01].points[0].positions[0]) <= 40.0 + 1e-9
        # a burst of 100 000-point previews: refused before decoding; the node still answers
        points = 100_000
        big = ObstaclePreview(0.02, ids_o, np.linspace(0.0, 0.3, points),
                              np.tile(centre, (points, 1))[:, None])
        msg = obstacle_preview_to_msg(big)
        peer.tick(0.02)
        for _ in range(20):
            peer.pub_o.publish(msg)
        assert peer.set("alpha", 1.0).successful         # the parameter service answers
        f, o = good(0.03)
        peer.tick(0.03, force_preview_to_msg(f), obstacle_preview_to_msg(o))
        assert wait_for(lambda: 0.03 in peer.force and 0.03 in peer.obst, 30.0)
        assert proc.poll() is None
        assert stop_process(proc) == 0
    log = proc.stdout.read()
    assert "contact_normal = 1e+300 N above max_force_limit" in log, log
    assert "bytes, more than max_preview_bytes" in log and "not decoded" in log, log
    assert "Traceback" not in log


# -- stopping ------------------------------------------------------------------------------------
NODES = ("sim_bridge", "whole_body_controller", "constraint_smoother", "recorder", "bag_player")


def _signal(proc, how: str) -> None:
    if how == "two SIGINTs 50 ms apart":
        os.killpg(proc.pid, signal.SIGINT)
        time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
    else:
        os.killpg(proc.pid, getattr(signal, how))


@pytest.mark.parametrize("how", ["SIGINT", "SIGTERM", "two SIGINTs 50 ms apart"])
def test_every_node_stops_cleanly(spawn, tmp_path, how):
    """Each node (the sim waiting for its peers, the others idle or playing) exits 0 without a
    traceback; the time it took is printed (measured, not asserted: wall time is noisy)."""
    extra = {"recorder": ["-p", f"output:={tmp_path / 'bag'}"],
             "bag_player": ["-p", f"bag:={GOLDEN / 'e2_jump'}", "-p", "rate:=0.1"]}
    procs = {n: spawn([str(BIN / n), "--ros-args", *extra.get(n, [])]) for n in NODES}
    with Participant("stop_observer") as p:
        assert wait_for(lambda: set(NODES) <= set(p.node.get_node_names()), 60.0), \
            p.node.get_node_names()
    took = {}
    for name, proc in procs.items():
        t0 = time.monotonic()
        _signal(proc, how)
        proc.wait(30.0)
        took[name] = round(time.monotonic() - t0, 2)
    print(f"{how}: seconds to exit {took}")
    for name, proc in procs.items():
        out = proc.stdout.read()
        assert proc.returncode == 0, (name, out)
        for bad in ("Traceback", "RCLError", "KeyboardInterrupt", "context is invalid"):
            assert bad not in out, (name, out)
