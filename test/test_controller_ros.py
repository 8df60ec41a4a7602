"""Over ROS, in-process (own rclpy Context and executor): one command per /joint_states of the right
length and joint order, labelled with the state's stamp; lockstep waits for the smoothed bounds of
the MPC step; every bad input gets a finite command within the limits and a diagnostic."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory  # noqa: E402

from controller_helpers import Q0, joint_state, lwr, smoothed_obstacle_msg, tip_pose  # noqa: E402
from smooth_constraint_control.contract.bound_msgs import smoothed_obstacles_to_msg  # noqa: E402
from smooth_constraint_control.contract.command_msgs import command_from_msg  # noqa: E402
from smooth_constraint_control.contract.errors import ConfigError  # noqa: E402
from whole_body_controller.config import ControllerConfig  # noqa: E402
from whole_body_controller.node import WholeBodyControllerNode  # noqa: E402
from whole_body_controller.runtime import ControllerRuntime  # noqa: E402


class Rig:
    def __init__(self, overrides):
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx)
        self.node = WholeBodyControllerNode(context=self.ctx, parameter_overrides=overrides)
        self.peer = rclpy.create_node("controller_test_peer", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(self.peer)
        self.commands, self.diags = [], []
        self.peer.create_subscription(Float64MultiArray, "/effort_controller/commands",
                                      self.commands.append, 100)
        self.peer.create_subscription(DiagnosticArray, "/whole_body_controller/diagnostics",
                                      self.diags.append, 100)
        self.pub_js = self.peer.create_publisher(JointState, "/joint_states", 100)
        self.pub_obs = self.peer.create_publisher(MultiDOFJointTrajectory,
                                                  "/constraints/smoothed_obstacles", 100)
        self.pub_force = self.peer.create_publisher(JointTrajectory,
                                                    "/constraints/smoothed_force_limits", 100)
        self.spin_until(lambda: self.pub_js.get_subscription_count() > 0
                        and self.pub_obs.get_subscription_count() > 0, 5.0)

    def spin_until(self, cond, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end and not cond():
            self.ex.spin_once(timeout_sec=0.01)
        return cond()

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.peer.destroy_node()
        rclpy.shutdown(context=self.ctx)


@pytest.fixture
def rig_factory():
    rigs = []

    def make(**params):
        params.setdefault("scenario_file", "e2_obstacle.yaml")   # its obstacle and timing
        r = Rig([Parameter(k, value=v) for k, v in params.items()])
        rigs.append(r)
        return r
    yield make
    for r in rigs:
        r.close()


def test_one_command_per_state_in_urdf_order(rig_factory):
    rig = rig_factory(lockstep=False)
    robot = lwr()
    names = robot.joint_names
    perm = [6, 0, 5, 1, 4, 2, 3]                      # reordered on the wire
    q = Q0 + 0.01 * np.arange(7)
    rig.pub_js.publish(joint_state(0.25, [names[i] for i in perm], q[perm], np.zeros(7)))
    assert rig.spin_until(lambda: len(rig.commands) >= 1, 10.0)
    rig.spin_until(lambda: False, 0.2)
    assert len(rig.commands) == 1
    tau, stamp = command_from_msg(rig.commands[0], 7)
    assert stamp == pytest.approx(0.25, abs=1e-9)
    # an in-process run of the same core, with the node's config, on the state in URDF order
    expected, _ = ControllerRuntime(robot, rig.node.config).tick(0.25, q, np.zeros(7))
    assert np.allclose(tau, expected.tau, atol=1e-9)


def test_real_time_a_burst_of_states_is_answered_by_the_newest(rig_factory):
    """Not lockstep: states that arrive while the controller is busy are not queued up (each an
    old answer, the controller falling further behind): it answers the newest two (KEEP_LAST 2:
    a state that came with the next one is answered too)."""
    rig = rig_factory(lockstep=False)
    names = lwr().joint_names
    stamps = [round(0.001 * (k + 1), 9) for k in range(20)]
    for t in stamps:                       # all published before the controller runs at all
        rig.pub_js.publish(joint_state(t, names, Q0, np.zeros(7)))
    assert rig.spin_until(lambda: any(command_from_msg(c, 7)[1] == pytest.approx(stamps[-1], abs=1e-9)
                                      for c in rig.commands), 10.0)
    rig.spin_until(lambda: False, 0.2)
    answered = [command_from_msg(c, 7)[1] for c in rig.commands]
    assert len(answered) < len(stamps) / 2, answered
    assert answered[-2:] == pytest.approx(stamps[-2:], abs=1e-9) and answered == sorted(answered)


def test_lockstep_waits_for_the_smoothed_bounds(rig_factory):
    rig = rig_factory(lockstep=True)
    robot = lwr()
    rig.pub_js.publish(joint_state(0.015, robot.joint_names, Q0, np.zeros(7)))
    rig.spin_until(lambda: False, 0.2)
    assert rig.commands == []                          # waiting for the MPC step 0.010
    centre = tip_pose(robot, Q0).translation + np.array([0.0, 0.4, 0.0])
    rig.pub_obs.publish(smoothed_obstacles_to_msg(smoothed_obstacle_msg(0.010, ["obstacle_1"], [centre])))
    assert rig.spin_until(lambda: len(rig.commands) == 1, 10.0)
    tau, stamp = command_from_msg(rig.commands[0], 7)
    assert stamp == pytest.approx(0.015, abs=1e-9)


def test_real_time_the_first_command_waits_for_its_readers(rig_factory):
    """Out of lockstep too, the sim's step 0 awaits the answer to its first state, and a command
    sent before the sim's subscription is matched is lost (volatile): under a CPU hog the sim
    then held for its startup_timeout (30 s) though the recorder had the command. The first
    command waits for the readers its start_gate names (here one that subscribes 1.5 s late, after
    the controller's wait for the first smoothed bounds, lockstep_timeout 0.5 s)."""
    rig = rig_factory(lockstep=False, start_gate=["effort_controller/commands=late_sim"])
    late = rclpy.create_node("late_sim", context=rig.ctx)
    got = []
    timer = threading.Timer(1.5, lambda: late.create_subscription(
        Float64MultiArray, "/effort_controller/commands", got.append, 100))
    timer.start()
    try:
        rig.pub_js.publish(joint_state(0.0, lwr().joint_names, Q0, np.zeros(7)))
        assert rig.spin_until(lambda: rig.commands, 10.0)
        assert len(list(late.subscriptions)) == 1, "the first command went out before its reader"
        assert len(rig.commands) == 1
        rig.ex.add_node(late)
        assert rig.spin_until(lambda: got, 5.0), "the first command did not reach its reader"
        assert command_from_msg(got[0], 7)[1] == pytest.approx(0.0, abs=1e-9)
    finally:
        timer.cancel()
        timer.join()
        rig.ex.remove_node(late)
        late.destroy_node()


def test_a_start_gate_naming_a_topic_it_does_not_publish_is_reported_not_raised(rig_factory):
    """A gate entry for a topic the controller does not publish (a hand-written start_gate):
    the first command still goes out and the node keeps running, the gate reported as not
    applied (before, the ConfigError escaped the callback and stopped the node's spin)."""
    rig = rig_factory(lockstep=False, start_gate=["joint_states=whole_body_controller"])
    rig.pub_js.publish(joint_state(0.0, lwr().joint_names, Q0, np.zeros(7)))
    assert rig.spin_until(lambda: rig.commands, 10.0)
    rig.pub_js.publish(joint_state(0.001, lwr().joint_names, Q0, np.zeros(7)))
    assert rig.spin_until(lambda: len(rig.commands) >= 2, 10.0)


BAD_STATES = {
    "missing": lambda n, q: joint_state(0.001, n[:6], q[:6], np.zeros(6)),
    "extra": lambda n, q: joint_state(0.002, n + ["gripper"], list(q) + [0.0], np.zeros(8)),
    "lengths": lambda n, q: joint_state(0.003, n, q[:5], np.zeros(7)),
    "nan": lambda n, q: joint_state(0.004, n, [np.nan] + list(q[1:]), np.zeros(7)),
    "inf_velocity": lambda n, q: joint_state(0.005, n, q, [np.inf] + [0.0] * 6),
}
KEYWORD = {"missing": "missing joints", "extra": "extra joints", "lengths": "positions",
           "nan": "NaN", "inf_velocity": "NaN or inf"}


def test_bad_inputs_answered_and_diagnosed(rig_factory):
    rig = rig_factory(lockstep=False, diagnostics_every=1)
    robot = lwr()
    names = robot.joint_names
    lim = robot.limits.tau_max
    rig.pub_js.publish(joint_state(0.0, names, Q0, np.zeros(7)))   # a good one first
    assert rig.spin_until(lambda: len(rig.commands) == 1 and rig.diags, 10.0)
    rig.spin_until(lambda: False, 0.1)

    def diag_text():
        return " ".join(s.message for d in rig.diags for s in d.status)
    for k, (case, make) in enumerate(BAD_STATES.items()):
        rig.diags.clear()
        rig.pub_js.publish(make(names, Q0))
        assert rig.spin_until(lambda: len(rig.commands) == k + 2 and KEYWORD[case] in diag_text(),
                              10.0), (case, diag_text())
        tau, stamp = command_from_msg(rig.commands[-1], 7)   # raises on NaN / wrong length
        assert np.all(np.abs(tau) <= lim), case
        text = " ".join(s.message for d in rig.diags for s in d.status)
        assert KEYWORD[case] in text, (case, text)
        assert max(s.level[0] if isinstance(s.level, bytes) else s.level
                   for d in rig.diags for s in d.status) >= 1
    # bad smoothed messages: NaN, unknown id, far-future stamp
    centre = tip_pose(robot, Q0).translation + np.array([0.0, 0.4, 0.0])
    nan_msg = smoothed_obstacles_to_msg(smoothed_obstacle_msg(0.005, ["obstacle_1"], [centre]))
    nan_msg.points[0].transforms[0].translation.x = float("nan")
    cases = [("NaN", nan_msg),
             ("unknown obstacle ids", smoothed_obstacles_to_msg(
                 smoothed_obstacle_msg(0.005, ["obstacle_1", "ghost"], [centre, centre]))),
             ("in the future", smoothed_obstacles_to_msg(
                 smoothed_obstacle_msg(50.0, ["obstacle_1"], [centre])))]
    for j, (word, msg) in enumerate(cases):
        rig.diags.clear()
        rig.pub_obs.publish(msg)
        rig.spin_until(lambda: False, 0.1)
        n_before = len(rig.commands)
        rig.pub_js.publish(joint_state(0.006 + 0.001 * j, names, Q0, np.zeros(7)))
        assert rig.spin_until(lambda: len(rig.commands) == n_before + 1 and word in diag_text(),
                              10.0), (word, diag_text())
        tau, _ = command_from_msg(rig.commands[-1], 7)
        assert np.all(np.abs(tau) <= lim)
        text = " ".join(s.message for d in rig.diags for s in d.status)
        assert word in text, (word, text)
    # a bad force-limit message is diagnosed too (NaN value)
    rig.diags.clear()
    bad = JointTrajectory()
    bad.joint_names = ["contact_normal"]
    from trajectory_msgs.msg import JointTrajectoryPoint
    bad.points = [JointTrajectoryPoint(positions=[float("nan")])]
    rig.pub_force.publish(bad)
    rig.spin_until(lambda: False, 0.1)
    rig.pub_js.publish(joint_state(0.01, names, Q0, np.zeros(7)))
    assert rig.spin_until(lambda: "NaN" in diag_text(), 10.0), diag_text()
    # a NaN contact wrench is diagnosed (WARN) and ignored
    from geometry_msgs.msg import WrenchStamped
    pub_w = rig.peer.create_publisher(WrenchStamped, "/contact_wrench", 100)
    rig.spin_until(lambda: pub_w.get_subscription_count() > 0, 5.0)
    rig.diags.clear()
    w = WrenchStamped()
    w.header.frame_id = "world"
    w.wrench.force.z = float("nan")
    pub_w.publish(w)
    rig.spin_until(lambda: False, 0.1)
    rig.pub_js.publish(joint_state(0.0105, names, Q0, np.zeros(7)))
    assert rig.spin_until(lambda: "contact_wrench" in diag_text(), 10.0), diag_text()
    # still alive and answering good states
    n_before = len(rig.commands)
    rig.pub_js.publish(joint_state(0.011, names, Q0, np.zeros(7)))
    assert rig.spin_until(lambda: len(rig.commands) == n_before + 1, 10.0)


def test_parameter_changes_validated(rig_factory):
    rig = rig_factory(lockstep=False)
    node = rig.node
    bad = node.set_parameters([Parameter("kp_position", value=-1.0)])[0]
    assert not bad.successful
    bad = node.set_parameters([Parameter("joint_limit_dt", value=0.0005)])[0]
    assert not bad.successful and "larger than dt" in bad.reason
    bad = node.set_parameters([Parameter("obstacle_ids", value=["x"])])[0]
    assert not bad.successful
    good = node.set_parameters([Parameter("kp_position", value=100.0)])[0]
    assert good.successful and node.runtime.controller.frame_task.kp_pos == 100.0


def test_lockstep_timeout_answers_with_error(rig_factory):
    """No smoother: after lockstep_timeout the state is answered anyway, with an ERROR diagnostic."""
    rig = rig_factory(lockstep=True, lockstep_timeout=0.2, diagnostics_every=1)
    robot = lwr()
    rig.pub_js.publish(joint_state(0.02, robot.joint_names, Q0, np.zeros(7)))
    assert rig.spin_until(lambda: len(rig.commands) == 1, 10.0)
    tau, stamp = command_from_msg(rig.commands[0], 7)
    assert stamp == pytest.approx(0.02, abs=1e-9)
    assert rig.spin_until(lambda: any("lockstep" in s.message and s.level == b"\x02"
                                      for d in rig.diags for s in d.status), 5.0)


def test_placeholders_mean_none():
    """ROS parameters cannot be empty lists: [''] obstacle ids / coupled ids and a 1-value
    sinusoid centre mean 'none' / 'the first state's position'; an empty id among real ones is
    refused, not dropped."""
    cfg = ControllerConfig.from_parameters(dict(obstacle_ids=[""], obstacle_radii=[0.0],
                                                task_mode="force"))
    assert cfg.obstacle_ids == () and cfg.obstacle_radii == ()
    assert cfg.coupled_bound_ids == () and cfg.coupled_bound_matrix == () and cfg.sinusoid_centre == ()
    cfg = ControllerConfig.from_parameters(dict(obstacle_ids=["a", "b"], obstacle_radii=[0.1, 0.2],
                                                coupled_bound_ids=["f3"], coupled_bound_matrix=[1.0],
                                                sinusoid_centre=[0.5, 0.0, 0.3]))
    assert cfg.obstacle_ids == ("a", "b") and cfg.obstacle_radii == (0.1, 0.2)
    assert cfg.coupled_bound_ids == ("f3",) and cfg.sinusoid_centre == (0.5, 0.0, 0.3)
    assert cfg.parameters()["coupled_bound_ids"] == ["f3"]
    assert ControllerConfig().parameters()["obstacle_ids"] == [""]    # declared as the placeholder
    with pytest.raises(ConfigError, match="obstacle ids"):
        ControllerConfig(obstacle_ids=["a", "", "b"], obstacle_radii=[0.1, 0.0, 0.2])
    with pytest.raises(ConfigError, match="sinusoid_centre"):
        ControllerConfig(sinusoid_centre=[1.0, 2.0])
