"""The sim's per-step messages as bytes (sim_bridge.state_codec): /clock, /contact_wrench and
/joint_states written in place equal rclpy's serialization of the messages of sim_bridge.messages
byte for byte but CDR's padding (uninitialised by the serializer, zeros here), deserialize to
those messages, and are what an rclpy publisher of the message objects sends; the step's list is
in the lockstep protocol's order."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory  # noqa: E402

from sim_bridge.messages import clock_msg, joint_state_msg, wrench_msg  # noqa: E402
from sim_bridge.state_codec import SimStateCodec, time_ns  # noqa: E402
from sim_bridge.world import ContactWrench, SimWorld  # noqa: E402
from smooth_constraint_control.contract import topics  # noqa: E402
from smooth_constraint_control.contract.bound_msgs import (force_preview_to_msg,  # noqa: E402
                                                           obstacle_preview_to_msg)
from smooth_constraint_control.contract.scenario_file import load_scenario  # noqa: E402
from smooth_constraint_control.node_support.cdr_layout import padding  # noqa: E402
from wire import wire_bytes  # noqa: E402


def _masked(data: bytes, msg) -> tuple[bytes, int]:
    """(data with the message's padding bytes zeroed and cut to its content size, that size)."""
    pad, size = padding(msg, len(serialize_message(msg)))
    b = bytearray(data[:size])
    for i in pad:
        b[i] = 0
    return bytes(b), size


def _cases(rng, names):
    n = len(names)
    special = np.array([0.0, -0.0, 1e-300, -1e300, np.inf, -np.inf, np.pi])
    for k in range(60):
        t = [0.0, 1e-9, 0.001, 4.2, 2.0 ** 31 - 1.0][k] if k < 5 else float(rng.uniform(0, 3600))
        if k % 7 == 6:
            q, qd, e = (rng.choice(special, n) for _ in range(3))
            f, tq = rng.choice(special, 3), rng.choice(special, 3)
        else:
            q, qd, e = rng.normal(size=(3, n)) * 10.0 ** rng.integers(-8, 4)
            f, tq = rng.normal(size=(2, 3)) * 50
        yield t, q, qd, e, ContactWrench(f, tq, 1, 0)


def test_bytes_equal_rclpys_serialization_of_the_messages(lwr):
    rng = np.random.default_rng(5)
    names = lwr.joint_names
    codec = SimStateCodec(names)
    for t, q, qd, e, w in _cases(rng, names):
        ns = time_ns(t)
        for fast, msg, kind in ((codec.clock(ns), clock_msg(t), Clock),
                                (codec.wrench(ns, w), wrench_msg(t, w), WrenchStamped),
                                (codec.joint_state(ns, q, qd, e), joint_state_msg(t, names, q, qd, e),
                                 JointState)):
            general, size = _masked(serialize_message(msg), msg)
            assert len(fast) == size and fast == general, (kind.__name__, t)
            back = deserialize_message(fast, kind)
            assert back == msg
    # the nanoseconds of the stamp are the contract's rounding of t (bound_msgs.time_to_msg)
    assert deserialize_message(codec.clock(time_ns(0.0015)), Clock).clock.nanosec == 1_500_000


def test_the_bytes_are_what_an_rclpy_publisher_of_the_messages_sends(lwr):
    rng = np.random.default_rng(9)
    names = lwr.joint_names
    codec = SimStateCodec(names)
    _, q, qd, e, w = next(_cases(rng, names))
    t, ns = 12.345, time_ns(12.345)
    for msg, fast, kind in ((clock_msg(t), codec.clock(ns), Clock),
                            (wrench_msg(t, w), codec.wrench(ns, w), WrenchStamped),
                            (joint_state_msg(t, names, q, qd, e), codec.joint_state(ns, q, qd, e),
                             JointState)):
        wire_object, wire_codec = wire_bytes(kind, [msg, fast])
        a, size = _masked(wire_object, msg)
        assert len(wire_object) == len(wire_codec) == size
        assert a == _masked(wire_codec, msg)[0]
        assert deserialize_message(wire_codec, kind) == msg


@pytest.mark.parametrize("scenario_file", ["e2_obstacle.yaml", "e1_force.yaml"])
def test_a_step_is_published_in_the_protocols_order(lwr, scenario_file):
    """/clock, the previews on MPC steps only (the contract's preview messages), /contact_wrench,
    /joint_states (stamped t_k, the world's state), as docs/lockstep_protocol.md orders them."""
    scenario = load_scenario(scenario_file, lwr)
    w = SimWorld(scenario, lwr)
    codec = SimStateCodec(lwr.joint_names)
    mpc_steps = [k for k in range(25) if w.player.is_mpc_step(k)]
    assert 0 < len(mpc_steps) < 25
    for k in range(25):
        out = codec.step(w, k)
        order = [topic for topic, _ in out]
        previews = [topics.FORCE_LIMIT_PREVIEW, topics.OBSTACLE_PREVIEW] if k in mpc_steps else []
        assert order == [topics.CLOCK, *previews, topics.CONTACT_WRENCH, topics.JOINT_STATES]
        if previews:    # the codecs' bytes: the contract's preview messages
            for (_, data), kind, msg in (
                    (out[1], JointTrajectory, force_preview_to_msg(w.player.force_preview(k))),
                    (out[2], MultiDOFJointTrajectory,
                     obstacle_preview_to_msg(w.player.obstacle_preview(k)))):
                assert isinstance(data, bytes) and deserialize_message(data, kind) == msg
        js = deserialize_message(out[-1][1], JointState)
        assert (js.header.stamp.sec, js.header.stamp.nanosec) == divmod(w.player.t_ns(k), 10 ** 9)
        assert list(js.name) == list(lwr.joint_names)
        assert np.array_equal(js.position, w.q) and np.array_equal(js.velocity, w.qd)
        assert [t for t, _ in codec.step(w, k, previews=False)] == [
            topics.CLOCK, topics.CONTACT_WRENCH, topics.JOINT_STATES]
        w.step(w.gravity())


@pytest.mark.parametrize("scenario_file", ["e2_obstacle.yaml", "e1_force.yaml", "e2_onto_tool.yaml"])
def test_prepare_makes_every_preview_layout_of_the_run_before_the_loop(lwr, scenario_file,
                                                                      monkeypatch):
    """A preview of a shape not seen before costs a layout (≈ 1 ms: in real time an overrun at
    the MPC step where it first comes, e.g. E2's jump entering the horizon at 2.3 s). After
    ``prepare`` the previews of every MPC step of the run (their own shapes, from the player)
    are encoded without a new layout; without it, a new one is made during the run."""
    import smooth_constraint_control.node_support.bound_codecs as bc
    scenario = load_scenario(scenario_file, lwr)
    player = SimWorld(scenario, lwr).player
    steps = range(0, scenario.n_steps + 1, scenario.mpc_every)
    made = []
    layout_of = bc.layout_of
    monkeypatch.setattr(bc, "layout_of", lambda *a, **kw: made.append(1) or layout_of(*a, **kw))
    lazy = SimStateCodec(lwr.joint_names)
    lazy._force_preview.encode(player.force_preview(0))
    lazy._obstacle_preview.encode(player.obstacle_preview(0))
    before = len(made)
    for k in steps:
        lazy._force_preview.encode(player.force_preview(k))
        lazy._obstacle_preview.encode(player.obstacle_preview(k))
    assert len(made) > before, "every preview of this run has the shape of step 0's"
    codec = SimStateCodec(lwr.joint_names)
    codec.prepare(player)
    made.clear()
    for k in steps:
        for data, kind, msg in (
                (codec._force_preview.encode(player.force_preview(k)), JointTrajectory,
                 force_preview_to_msg(player.force_preview(k))),
                (codec._obstacle_preview.encode(player.obstacle_preview(k)),
                 MultiDOFJointTrajectory, obstacle_preview_to_msg(player.obstacle_preview(k)))):
            assert isinstance(data, bytes) and deserialize_message(data, kind) == msg
    assert made == [], f"{len(made)} layouts made during the run"


def test_the_robot_markers_bytes_are_the_messages_for_every_shape_kind():
    """/robot_markers as the sim writes them (RobotMarkersCodec) decode to robot_markers_msg's
    message, for the LWR (spheres, cylinders) and the Panda (meshes, boxes), and for a capsule
    (a cylinder and two end spheres, offset along its axis); no shape: an empty array."""
    import coal
    import pinocchio as pin
    from rclpy.serialization import deserialize_message, serialize_message
    from visualization_msgs.msg import Marker, MarkerArray
    from sim_bridge.link_shapes import LinkShapes, _shapes_of
    from sim_bridge.messages import robot_markers_msg
    from sim_bridge.state_codec import RobotMarkersCodec
    from smooth_constraint_control.contract.scenario import RobotSpec
    from smooth_constraint_control.models.robot_model import load_robot_model, scenario_robot_model

    panda = scenario_robot_model(RobotSpec(description="example-robot-data:panda", locked_joints=(
        "panda_finger_joint1=0.0", "panda_finger_joint2=0.0")))
    for robot, kinds in ((load_robot_model(), {Marker.SPHERE, Marker.CYLINDER}),
                         (panda, {Marker.MESH_RESOURCE, Marker.CUBE})):
        links = LinkShapes(robot)
        codec = RobotMarkersCodec(links.shapes)
        poses = links.poses(np.linspace(-0.3, 0.3, robot.nv))
        got = deserialize_message(codec.encode(1_234_000_000, poses), MarkerArray)
        want = deserialize_message(serialize_message(robot_markers_msg(1.234, links.shapes, poses)),
                                   MarkerArray)
        assert got == want and {m.type for m in got.markers} == kinds
        assert len(got.markers) == len(robot.collision_model.geometryObjects) and not links.left_out
        codec._layout = None           # the general path: the message itself, the publish serializes
        assert codec.encode(1_234_000_000, poses) == robot_markers_msg(1.234, links.shapes, poses)
    capsule = pin.GeometryObject("cap", 0, pin.SE3.Identity(), coal.Capsule(0.05, 0.4))
    body, end0, end1 = _shapes_of(3, capsule)
    assert (body.kind, body.scale) == ("cylinder", (0.1, 0.1, 0.4)) and body.offset is None
    assert [e.offset.translation[2] for e in (end0, end1)] == [-0.2, 0.2]
    assert end0.scale == (0.1, 0.1, 0.1) and end0.geometry == 3
    empty = RobotMarkersCodec([])
    assert deserialize_message(empty.encode(0, np.zeros((0, 7))), MarkerArray).markers == []
