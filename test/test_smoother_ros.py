"""The constraint_smoother node over ROS (a process started by the ``spawn`` fixture, sim time from
/clock published here): previews in, smoothed messages out whose point 0 equals the core's output
for the same input (through the same message conversion); the radii topic of the sphere
formulation; markers with their frame; run-time parameters validated with a reason; bad messages
logged, answered from the last good preview, the node alive."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import yaml
import pytest

rclpy = pytest.importorskip("rclpy")
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.msg import ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from conftest import stop_process, wait_for  # noqa: E402
from system_support import ThreadedParticipant  # noqa: E402
from constraint_smoother.smoother import ConstraintSmoother, preview_of  # noqa: E402
from smooth_constraint_control.contract import bound_msgs as bm  # noqa: E402
from smoother_helpers import smoother_config
from smooth_constraint_control.contract.bounds import ForceLimitPreview, ObstaclePreview  # noqa: E402

SMOOTHER = str(Path(sys.executable).parent / "constraint_smoother")
T, HORIZON = 0.01, 0.3
FIDS, OIDS = ("contact_normal",), ("obstacle_1",)
F_T, F_V = np.array([0.0, 0.153, 0.31]), np.array([[40.0], [15.0], [25.0]])
O_T = np.array([0.0, 0.207])
O_C = np.array([[[0.5, 0.3, 0.2]], [[0.5, 0.15, 0.25]]])


class Peer(ThreadedParticipant):
    """The sim's side (clock and previews) and the controller's (smoothed topics) in this process."""

    def __init__(self):
        super().__init__("smoother_test_peer")
        n = self.node
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.force, self.obst, self.radii, self.markers = {}, {}, {}, []
        stamp = lambda m: round(bm.time_from_msg(m.header.stamp), 6)  # noqa: E731
        n.create_subscription(JointTrajectory, "/constraints/smoothed_force_limits",
                              lambda m: self.force.setdefault(stamp(m), m), qos)
        self.sub_o = n.create_subscription(MultiDOFJointTrajectory, "/constraints/smoothed_obstacles",
                                           lambda m: self.obst.setdefault(stamp(m), m), qos)
        n.create_subscription(JointTrajectory, "/constraints/smoothed_obstacle_radii",
                              lambda m: self.radii.setdefault(stamp(m), m), qos)
        n.create_subscription(MarkerArray, "/constraints/markers", self.markers.append, 10)
        self.clock = n.create_publisher(Clock, "/clock", qos)
        self.pub_f = n.create_publisher(JointTrajectory, "/constraints/force_limit_preview", qos)
        self.pub_o = n.create_publisher(MultiDOFJointTrajectory, "/constraints/obstacle_preview", qos)
        self.params = n.create_client(SetParameters, "/constraint_smoother/set_parameters")
        self.start()

    def connected(self, timeout=30.0):
        """Both directions matched: our publishers to the node's subscriptions and the node's
        obstacle publisher to ours (else the first outputs can be sent before we listen)."""
        return wait_for(lambda: self.pub_f.get_subscription_count() > 0
                        and self.sub_o.get_publisher_count() > 0
                        and self.pub_o.get_subscription_count() > 0
                        and self.clock.get_subscription_count() > 0
                        and self.params.service_is_ready(), timeout)

    def tick(self, t, force_msg=None, obst_msg=None):
        self.clock.publish(Clock(clock=bm.time_to_msg(t)))
        time.sleep(0.005)
        if force_msg is not None:
            self.pub_f.publish(force_msg)
        if obst_msg is not None:
            self.pub_o.publish(obst_msg)

    def set(self, name, value):
        v = ParameterValue()
        if isinstance(value, str):
            v.type, v.string_value = ParameterType.PARAMETER_STRING, value
        else:
            v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, float(value)
        fut = self.params.call_async(SetParameters.Request(parameters=[ParameterMsg(name=name, value=v)]))
        assert wait_for(fut.done, 10.0)
        return fut.result().results[0]



@pytest.fixture
def peer():
    with Peer() as p:
        yield p


def previews(t):
    ft, fv = preview_of(F_T, F_V, t, HORIZON)
    ot, oc = preview_of(O_T, O_C, t, HORIZON)
    return ForceLimitPreview(t, FIDS, ft, fv), ObstaclePreview(t, OIDS, ot, oc)


def scenario_file(directory: Path, force: bool = True) -> Path:
    """A scenario with this test's horizon, obstacle and (if ``force``) force bound: the timing and
    the ids are the scenario's, so the node takes them from its scenario_file."""
    path = directory / f"smoother_test{'_force' if force else ''}.yaml"
    doc = {"name": "smoother_test", "duration": 1.0, "preview_horizon": HORIZON,
           "robot": {"q0": [0.0, -0.6, 0.0, 1.5, 0.0, -1.0416, 0.0]},
           "world": {"obstacles": {"obstacle_1": {"radius": 0.05}}},
           "schedules": {"obstacles": {"obstacle_1": [{"t": 0.0, "position": [0.5, 0.3, 0.2]}]}}}
    if force:
        doc["schedules"]["force_limits"] = {"contact_normal": [{"t": 0.0, "value": 40.0}]}
    path.write_text(yaml.safe_dump(doc))
    return path


def start(spawn, tmp_path, formulation, *extra, force: bool = True):
    return spawn([SMOOTHER, "--ros-args", "-p", "use_sim_time:=true",
                  "-p", f"scenario_file:={scenario_file(tmp_path, force)}",
                  "-p", f"obstacle_formulation:={formulation}", "-p", "obstacle_sides:=[-1, -1, 1]",
                  *extra])


def test_no_force_bound_configured_survives_force_previews(spawn, peer, tmp_path):
    """A scenario without force bound (E2): force previews, empty or not, are taken without an MPC and
    nothing is published on the force topic; the obstacles are smoothed as usual."""
    proc = start(spawn, tmp_path, "per_axis", force=False)
    assert peer.connected(), "the node's topics and parameter service did not appear"
    # the node's publisher can match our subscription after ours matched it: answers sent before
    # are lost (volatile), so the first tick is repeated until its answer comes back
    fp0, op0 = previews(0.0)
    assert wait_for(lambda: peer.tick(0.0, bm.force_preview_to_msg(fp0), bm.obstacle_preview_to_msg(op0))
                    or 0.0 in peer.obst, 30.0, period=0.1), "no answer to the first preview"
    for k in range(20):
        t = round(k * T, 9)
        fp, op = previews(t)
        empty = ForceLimitPreview(t, (), [0.0], np.zeros((1, 0)))
        peer.tick(t, bm.force_preview_to_msg(empty if k % 2 else fp), bm.obstacle_preview_to_msg(op))
    assert wait_for(lambda: len(peer.obst) >= 20, 20.0), sorted(peer.obst)
    time.sleep(0.3)
    assert proc.poll() is None, "the node stopped"
    assert peer.force == {}


def test_point0_equals_the_core_and_bad_input_is_survived(spawn, peer, tmp_path):
    proc = start(spawn, tmp_path, "per_axis")
    assert peer.connected(), "the node's topics and parameter service did not appear"
    core = ConstraintSmoother(smoother_config(method="mpc", preview_horizon=HORIZON, obstacle_sides=(-1, -1, 1)))
    steps = 40
    for k in range(steps):
        t = round(k * T, 9)
        fp, op = previews(t)
        fm, om = bm.force_preview_to_msg(fp), bm.obstacle_preview_to_msg(op)
        peer.tick(t, fm, om)
        # the core gets what the node gets: the previews through the message conversion
        core.set_force_preview(bm.force_preview_from_msg(fm), now=t if t > 0 else None)
        core.set_obstacle_preview(bm.obstacle_preview_from_msg(om), now=t if t > 0 else None)
        want_f, want_o = core.step_force(t), core.step_obstacles(t)
        assert wait_for(lambda: round(t, 6) in peer.force and round(t, 6) in peer.obst, 10.0), t
        got_f = bm.smoothed_force_from_msg(peer.force[round(t, 6)])
        got_o = bm.smoothed_obstacles_from_msg(peer.obst[round(t, 6)])
        np.testing.assert_allclose(got_f.values[0], want_f.values[0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(got_f.rates[0], want_f.rates[0], rtol=0, atol=1e-9)
        for a, b in ((got_o.positions, want_o.positions), (got_o.velocities, want_o.velocities),
                     (got_o.accelerations, want_o.accelerations)):
            np.testing.assert_allclose(a[0], b[0], rtol=0, atol=1e-9)
        assert len(got_f.times) == len(got_o.times) == int(round(HORIZON / T)) + 1  # the plan
    assert not peer.radii                                    # per_axis: no radii topic
    assert peer.markers and all(m.header.frame_id == "world" for m in peer.markers[-1].markers)

    # bad messages: each answered (lockstep) from the last good preview, then a good one works
    t = steps * T
    nan = bm.force_preview_to_msg(previews(t)[0])
    nan.points[0].positions = [float("nan")]
    short = bm.force_preview_to_msg(previews(t)[0])
    short.joint_names = ["contact_normal", "other"]
    empty = bm.obstacle_preview_to_msg(previews(t)[1])
    empty.points = []
    for k, (fm, om) in enumerate([(nan, None), (short, None), (None, empty)]):
        tk = round(t + k * T, 9)
        for m in (fm, om):
            if m is not None:
                m.header.stamp = bm.time_to_msg(tk)
        peer.tick(tk, fm, om)
        topic = peer.force if fm is not None else peer.obst
        assert wait_for(lambda: round(tk, 6) in topic, 10.0), f"no answer to bad message {k}"
        assert proc.poll() is None
    tk = round(t + 3 * T, 9)
    fp, op = previews(tk)
    peer.tick(tk, bm.force_preview_to_msg(fp), bm.obstacle_preview_to_msg(op))
    assert wait_for(lambda: round(tk, 6) in peer.force and round(tk, 6) in peer.obst, 10.0)
    f = bm.smoothed_force_from_msg(peer.force[round(tk, 6)])
    assert np.all(np.isfinite(f.values)) and f.values[0, 0] <= 40.0

    # run-time parameters: a good value accepted, bad ones refused with a reason
    res = peer.set("method", "mpc_dynamic")
    assert res.successful
    res = peer.set("method", "magic")
    assert not res.successful and "method = 'magic': one of" in res.reason
    res = peer.set("preview_horizon", 0.305)          # the scenario's: read-only
    assert not res.successful and "read-only" in res.reason
    res = peer.set("alpha", -1.0)
    assert not res.successful and res.reason
    assert proc.poll() is None
    code = stop_process(proc)
    log = proc.stdout.read()
    assert code == 0, log
    assert "NaN or inf" in log and "2 joint_names" in log and "no points" in log


def test_sphere_formulation_publishes_radii_and_markers(spawn, peer, tmp_path):
    proc = start(spawn, tmp_path, "sphere")
    assert peer.connected()
    core = ConstraintSmoother(smoother_config(method="mpc", preview_horizon=HORIZON, obstacle_formulation="sphere"))
    for k in range(30):
        t = round(k * T, 9)
        _fp, op = previews(t)
        om = bm.obstacle_preview_to_msg(op)
        peer.tick(t, None, om)
        core.set_obstacle_preview(bm.obstacle_preview_from_msg(om), now=t if t > 0 else None)
        want = core.step_obstacles(t)
        assert wait_for(lambda: round(t, 6) in peer.obst and round(t, 6) in peer.radii, 10.0), t
        got = bm.smoothed_obstacles_from_msg(peer.obst[round(t, 6)], peer.radii[round(t, 6)])
        np.testing.assert_allclose(got.radii[0], want.radii[0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(got.radius_rates[0], want.radius_rates[0], rtol=0, atol=1e-7)
        np.testing.assert_allclose(got.positions[0], want.positions[0], rtol=0, atol=1e-9)
    assert max(r for m in peer.radii.values() for r in m.points[0].positions) > 0.05   # it grew
    last = peer.markers[-1].markers
    assert {m.ns for m in last} == {"real/obstacle_1", "smoothed/obstacle_1"}
    assert all(m.header.frame_id == "world" and m.type == m.SPHERE for m in last)
    assert stop_process(proc) == 0


def test_free_running_answers_the_first_preview_at_once(spawn, peer, tmp_path):
    """free_running (real time): the first preview of each kind is answered at its stamp before
    sim time moves at all (the sim's step 0 waits for the controller's first command, which
    waits for these bounds); later ones only on the timer, every T of sim time."""
    proc = start(spawn, tmp_path, "per_axis", "-p", "free_running:=true", "-p",
                 "start_gate:=['constraints/smoothed_obstacles=1', 'constraints/smoothed_force_limits=1']")
    assert peer.connected(), "the node's topics and parameter service did not appear"
    fp0, op0 = previews(0.0)
    peer.tick(0.0, bm.force_preview_to_msg(fp0), bm.obstacle_preview_to_msg(op0))
    assert wait_for(lambda: 0.0 in peer.obst and 0.0 in peer.force, 20.0), \
        (sorted(peer.obst), sorted(peer.force))
    peer.tick(0.0, bm.force_preview_to_msg(fp0), bm.obstacle_preview_to_msg(op0))
    time.sleep(0.5)                       # a second preview at the same time: no answer of its own
    assert sorted(peer.obst) == [0.0] and sorted(peer.force) == [0.0]
    assert proc.poll() is None


def test_free_running_holds_a_preview_ahead_of_its_lagging_clock(spawn, peer, tmp_path):
    """free_running: the sim's preview can reach the node before the /clock of its time (both in
    one executor, after a stretch without a CPU). Stamped 30 ms ahead of the node's clock
    (more than future_tolerance, at most future_hold) it is held, not refused, and the timer's
    steps take it when sim time reaches it: the smoothed sphere goes to the new raw centre's
    robot side (y <= 0.1, obstacle side -1). A preview 0.9 s ahead is still refused."""
    proc = start(spawn, tmp_path, "per_axis", "-p", "free_running:=true", "-p",
                 "start_gate:=['constraints/smoothed_obstacles=1']", force=False)
    assert peer.connected(), "the node's topics and parameter service did not appear"
    op0 = previews(0.0)[1]
    assert wait_for(lambda: peer.tick(0.0, None, bm.obstacle_preview_to_msg(op0))
                    or 0.0 in peer.obst, 30.0, period=0.1), "no answer to the first preview"
    c = [[0.5, 0.1, 0.2]]
    news = ObstaclePreview(0.08, OIDS, [0.0, 0.3], [c, c])
    far = ObstaclePreview(0.95, OIDS, [0.0, 0.3], [[[0.5, -0.4, 0.2]]] * 2)
    for k in range(1, 21):
        t = round(k * T, 9)
        peer.tick(t)
        if k == 5:     # the node's sim time is 0.05 s
            time.sleep(0.05)
            peer.pub_o.publish(bm.obstacle_preview_to_msg(news))
            peer.pub_o.publish(bm.obstacle_preview_to_msg(far))
            time.sleep(0.05)
    assert wait_for(lambda: any(s >= 0.15 for s in peer.obst), 10.0), sorted(peer.obst)
    late = {s: bm.smoothed_obstacles_from_msg(m) for s, m in peer.obst.items() if s >= 0.09}
    assert late and all(o.positions[0, 0, 1] <= 0.1 + 1e-9 for o in late.values()), \
        {s: o.positions[0, 0, 1] for s, o in late.items()}
    code = stop_process(proc)
    log = proc.stdout.read()
    assert code == 0, log
    assert "stamp 0.950 s is ahead of sim time" in log and "stamp 0.080" not in log, log
