"""/joint_states and /contact_wrench read from bytes (node_support.state_codecs, the controller's
raw subscriptions): for bytes of the sim's shape the values equal ``deserialize_message`` bit for
bit and the controller's state equals ``state_from_msg`` of the message (q, q̇, stamp, bad,
issues), its measured normal force ``normal_force_from_msg``'s; every other message (reordered,
extra or missing names, a frame_id, no efforts, other lengths, another wrench frame, garbage) is
not read by the codec (None): the controller takes it the general way."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from smooth_constraint_control.contract.bound_msgs import time_to_msg  # noqa: E402
from smooth_constraint_control.node_support.state_codecs import JointStateCodec, WrenchCodec  # noqa: E402
from whole_body_controller.config import ControllerConfig  # noqa: E402
from whole_body_controller.messages import (normal_force, normal_force_from_msg,  # noqa: E402
                                            state_from_arrays, state_from_msg)


def _msg(t, names, q, qd, e, frame=""):
    m = JointState()
    m.header.stamp = time_to_msg(t)
    m.header.frame_id = frame
    m.name = list(names)
    m.position, m.velocity, m.effort = list(q), list(qd), list(e)
    return m


def _same_state(a, b):
    assert (a.stamp, a.bad, [(i.level, i.key, i.message) for i in a.issues]) == \
        (b.stamp, b.bad, [(i.level, i.key, i.message) for i in b.issues])
    for x, y in ((a.q, b.q), (a.qd, b.qd)):
        assert (x is None and y is None) or x.tobytes() == y.tobytes()


def test_the_sims_shape_reads_like_the_general_path(lwr):
    names, cfg, limits = lwr.joint_names, ControllerConfig(), lwr.limits
    codec = JointStateCodec(names)
    rng = np.random.default_rng(2)
    for k in range(80):
        t = float(rng.uniform(0, 1000))
        q = rng.uniform(limits.q_min, limits.q_max)
        qd = rng.normal(size=len(names)) * limits.qd_max * (0.5 if k % 3 else 1.5)   # some implausible
        e = rng.normal(size=len(names)) * 10
        if k % 11 == 5:
            q[k % len(names)] = [np.nan, np.inf, -np.inf][k % 3]
        data = serialize_message(_msg(t, names, q, qd, e))
        stamp, pos, vel, eff = codec.decode(data)
        msg = deserialize_message(data, JointState)
        assert stamp == msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        for a, b in ((pos, msg.position), (vel, msg.velocity), (eff, msg.effort)):
            assert a.tobytes() == np.asarray(b, float).tobytes()
        fast = state_from_arrays(stamp, pos, vel, names, 1.0, limits, cfg)
        _same_state(fast, state_from_msg(msg, names, 1.0, limits, cfg))
        # and what that state must be, independently: NaN/inf or a velocity beyond its limit
        # (x 1 + margin) is bad, anything else usable
        too_fast = np.abs(qd) > limits.qd_max * (1.0 + cfg.state_velocity_margin)
        if not np.isfinite(q).all():
            assert "NaN or inf" in fast.bad
        elif too_fast.any():
            assert "velocity" in fast.bad and names[int(np.argmax(np.abs(qd) / limits.qd_max))] in fast.bad
        else:
            assert not fast.bad and fast.q.tobytes() == q.tobytes()
        # and the codec's own bytes (what the sim publishes) read back the same
        assert codec.decode(codec.encode(int(round(t * 1e9)), q, qd, e))[0] == stamp


def test_other_shapes_are_left_to_the_general_path(lwr):
    names = list(lwr.joint_names)
    n = len(names)
    codec = JointStateCodec(names)
    q, qd, e = np.zeros(n), np.zeros(n), np.zeros(n)
    others = [_msg(1.0, names[::-1], q, qd, e),                     # reordered
              _msg(1.0, names + ["gripper"], np.zeros(n + 1), np.zeros(n + 1), np.zeros(n + 1)),
              _msg(1.0, names[:-1], q[:-1], qd[:-1], e[:-1]),         # one missing
              _msg(1.0, names, q, qd, e, frame="base"),
              _msg(1.0, names, q, qd, []),                            # no efforts
              _msg(1.0, [x.upper() for x in names], q, qd, e)]        # same lengths, other names
    for m in others:
        assert codec.decode(serialize_message(m)) is None
    good = serialize_message(_msg(1.0, names, q, qd, e))
    for junk in (b"", b"\x00\x01\x00\x00", good[:-1], good + b"\x00", bytes(len(good))):
        assert codec.decode(junk) is None


def _wrench(t, f, tq, frame="world"):
    m = WrenchStamped()
    m.header.stamp = time_to_msg(t)
    m.header.frame_id = frame
    m.wrench.force.x, m.wrench.force.y, m.wrench.force.z = (float(x) for x in f)
    m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z = (float(x) for x in tq)
    return m


def test_the_wrench_reads_like_the_general_path():
    codec = WrenchCodec()
    rng = np.random.default_rng(4)
    normal = np.array([0.1, -0.2, 1.0])
    for k in range(60):
        t = float(rng.uniform(0, 1000))
        f, tq = rng.normal(size=(2, 3)) * 30
        if k % 9 == 4:
            f[k % 3] = [np.nan, np.inf, -np.inf][k % 3]
        data = serialize_message(_wrench(t, f, tq))
        stamp, force, torque = codec.decode(data)
        msg = deserialize_message(data, WrenchStamped)
        assert stamp == msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        assert force.tobytes() == np.array([msg.wrench.force.x, msg.wrench.force.y,
                                            msg.wrench.force.z]).tobytes()
        assert torque.tobytes() == np.array([msg.wrench.torque.x, msg.wrench.torque.y,
                                             msg.wrench.torque.z]).tobytes()
        a, b = normal_force(force, normal), normal_force_from_msg(msg, normal)
        assert a[0] == b[0] or (a[0] is None and b[0] is None)
        assert (a[1] and a[1].message) == (b[1] and b[1].message)
        assert codec.decode(codec.encode(int(round(t * 1e9)), f, tq))[0] == stamp
    for other in (_wrench(1.0, np.ones(3), np.ones(3), frame="tool_tip"),
                  _wrench(1.0, np.ones(3), np.ones(3), frame="")):
        assert codec.decode(serialize_message(other)) is None
    assert codec.decode(b"\x00\x01\x00\x00" + bytes(60)) is None


def test_the_slot_reader_refuses_and_reads_as_the_layout_does(lwr):
    """Every single-byte change of a valid /joint_states and /contact_wrench message: the codec's
    SlotReader gives None exactly where Layout.decode does (a structural byte), and else the same
    stamp and values (a changed float, stamp or padding byte)."""
    rng = np.random.default_rng(4)
    js = JointStateCodec(lwr.joint_names)
    wrench = WrenchCodec()
    n = len(lwr.joint_names)
    cases = [(js, js.encode(123_456_789_012, *(rng.normal(size=n) for _ in range(3)))),
             (wrench, wrench.encode(5_000_000, rng.normal(size=3), rng.normal(size=3)))]
    refused = read = 0
    for codec, data in cases:
        for i in range(len(data)):
            bad = bytearray(data)
            bad[i] ^= 0x5A
            bad = bytes(bad)
            want, got = codec.layout.decode(bad), codec.decode(bad)
            if want is None:
                assert got is None, i
                refused += 1
                continue
            floats, times = want
            assert got[0] == float(times["stamp"][0])
            for name, value in zip(codec.fields, got[1:]):
                assert value.tobytes() == floats[name].tobytes(), (i, name)
            read += 1
        assert codec.decode(data[:-1]) is None and codec.decode(data + b"\0") is None
    assert refused > 50 and read > 50
