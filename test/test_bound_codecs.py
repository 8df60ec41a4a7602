"""The bounds' serialized path (node_support.bound_codecs): the smoother publishes the bytes a
codec writes, the controller reads its raw subscriptions with a codec, the sim publishes its
previews' bytes. Checked against
the general path, rclpy's own serializer and the contract's converters: the bytes deserialize to
``*_to_msg(v)`` and equal ``serialize_message(*_to_msg(v))`` byte for byte but CDR's padding (left
uninitialised by the serializer, zeros here), the values read are equal to
``*_from_msg(deserialize_message(b))`` bit for bit, for random values and shapes; bytes of another
shape, bad values and garbage go the general path and give its result or its MessageError."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory  # noqa: E402

from smooth_constraint_control.contract import bound_msgs as bm  # noqa: E402
from smooth_constraint_control.contract.bounds import (ForceLimitPreview, ObstaclePreview,  # noqa: E402
                                                       SmoothedForceLimits, SmoothedObstacles)
from smooth_constraint_control.node_support.bound_codecs import (force_codec, force_preview_codec,  # noqa: E402
                                                                 obstacle_preview_codec, obstacles_codec)
from smooth_constraint_control.node_support.cdr_layout import padding  # noqa: E402
from wire import wire_bytes  # noqa: E402


def obstacles(rng, ids=("obstacle_1", "obstacle_2"), points=151, stamp=None):
    times = np.round(np.arange(points) * 0.01, 9)
    shape = (points, len(ids), 3)
    return SmoothedObstacles(float(rng.uniform(0, 50)) if stamp is None else stamp, tuple(ids), times,
                             rng.normal(size=shape), rng.normal(size=shape), rng.normal(size=shape))


def force(rng, ids=("contact_normal",), points=151):
    times = np.round(np.arange(points) * 0.01, 9)
    return SmoothedForceLimits(float(rng.uniform(0, 50)), tuple(ids), times,
                               rng.uniform(0, 60, (points, len(ids))), rng.normal(size=(points, len(ids))))


def obstacle_preview(rng, ids=("obstacle_1", "obstacle_2"), points=16):
    """A raw preview: the schedule's few points (non-uniform times), as the sim publishes it."""
    times = np.round(np.cumsum(rng.uniform(0.001, 0.2, points)) - 0.001, 9)
    return ObstaclePreview(float(rng.uniform(0, 50)), tuple(ids), times,
                           rng.normal(size=(points, len(ids), 3)))


def force_preview(rng, ids=("contact_normal",), points=16):
    times = np.round(np.cumsum(rng.uniform(0.001, 0.2, points)) - 0.001, 9)
    return ForceLimitPreview(float(rng.uniform(0, 50)), tuple(ids), times,
                             rng.uniform(0, 60, (points, len(ids))))


def same(a, b):
    """Equal bit for bit: stamp, ids, times and every array."""
    assert a.stamp == b.stamp and a.ids == b.ids
    for name in ("times", "positions", "velocities", "accelerations", "values", "rates"):
        if hasattr(a, name):
            x, y = getattr(a, name), getattr(b, name)
            assert x.shape == y.shape and x.tobytes() == y.tobytes(), name


CASES = [(obstacles_codec, obstacles, bm.smoothed_obstacles_to_msg, bm.smoothed_obstacles_from_msg,
          MultiDOFJointTrajectory),
         (force_codec, force, bm.smoothed_force_to_msg, bm.smoothed_force_from_msg, JointTrajectory),
         (obstacle_preview_codec, obstacle_preview, bm.obstacle_preview_to_msg,
          bm.obstacle_preview_from_msg, MultiDOFJointTrajectory),
         (force_preview_codec, force_preview, bm.force_preview_to_msg, bm.force_preview_from_msg,
          JointTrajectory)]


@pytest.mark.parametrize("make_codec,make,to_msg,from_msg,msg_type", CASES)
def test_bytes_and_values_equal_the_general_path(make_codec, make, to_msg, from_msg, msg_type):
    rng = np.random.default_rng(7)
    writer, reader = make_codec(), make_codec()
    for k in range(40):
        points = int(rng.choice([2, 31, 151]))
        value = make(rng, points=points)
        msg = to_msg(value)
        general = serialize_message(msg)
        fast = writer.encode(value)
        assert isinstance(fast, bytes) and deserialize_message(fast, msg_type) == msg
        pad, size = padding(msg, len(general))
        assert len(fast) == size <= len(general) and not any(fast[i] for i in pad)
        keep = np.setdiff1d(np.arange(size), pad)
        assert np.array_equal(np.frombuffer(fast, np.uint8)[keep], np.frombuffer(general, np.uint8)[keep])
        expected = from_msg(deserialize_message(general, msg_type))
        same(reader.decode(general), expected)
        same(reader.decode(writer.encode(value)), expected)


def test_another_shape_or_fields_take_the_general_path():
    rng = np.random.default_rng(1)
    codec = obstacles_codec()
    codec.decode(serialize_message(bm.smoothed_obstacles_to_msg(obstacles(rng))))   # a layout known
    msg = bm.smoothed_obstacles_to_msg(obstacles(rng))
    for p in msg.points:      # no velocities / accelerations: from_msg takes zeros
        p.velocities, p.accelerations = [], []
    data = serialize_message(msg)
    same(codec.decode(data), bm.smoothed_obstacles_from_msg(msg))
    other = obstacles(rng, ids=("a",), points=7)     # other ids and length
    same(codec.decode(serialize_message(bm.smoothed_obstacles_to_msg(other))),
         bm.smoothed_obstacles_from_msg(bm.smoothed_obstacles_to_msg(other)))


def test_bad_values_and_garbage_are_the_general_paths_errors():
    rng = np.random.default_rng(2)
    codec = force_codec()
    good = force(rng)
    codec.decode(serialize_message(bm.smoothed_force_to_msg(good)))
    values = good.values.copy()
    values[3, 0] = np.nan
    bad = SmoothedForceLimits(good.stamp, good.ids, good.times, values, good.rates)
    msg = bm.smoothed_force_to_msg(bad)
    with pytest.raises(bm.MessageError) as general:
        bm.smoothed_force_from_msg(msg)
    with pytest.raises(bm.MessageError) as fast:
        codec.decode(serialize_message(msg))
    assert str(fast.value) == str(general.value)
    backwards = bm.smoothed_force_to_msg(good)
    backwards.points[5].time_from_start, backwards.points[6].time_from_start = \
        backwards.points[6].time_from_start, backwards.points[5].time_from_start
    with pytest.raises(bm.MessageError):
        codec.decode(serialize_message(backwards))
    whole = serialize_message(bm.smoothed_force_to_msg(good))
    for garbage in (b"", b"\x00\x01\x00\x00" + bytes(range(200)), whole[:len(whole) // 2]):
        with pytest.raises(bm.MessageError):
            codec.decode(garbage)


def test_times_the_layout_cannot_write_go_the_general_way():
    """A stamp beyond int32 seconds: time_to_msg's result (or its error), never wrapped bytes."""
    rng = np.random.default_rng(3)
    codec = obstacles_codec()
    value = obstacles(rng, stamp=3.0e9)
    try:
        expected = serialize_message(bm.smoothed_obstacles_to_msg(value))
    except Exception as exc:  # noqa: BLE001 - whichever error the general path raises
        with pytest.raises(type(exc)):
            codec.encode(value)
    else:
        got = codec.encode(value)
        data = got if isinstance(got, bytes) else serialize_message(got)
        assert deserialize_message(data, MultiDOFJointTrajectory) == \
            deserialize_message(expected, MultiDOFJointTrajectory)


@pytest.mark.parametrize("make_codec,make,to_msg,from_msg,msg_type", CASES)
def test_the_bytes_are_what_an_rclpy_publisher_of_the_message_sends(make_codec, make, to_msg,
                                                                   from_msg, msg_type):
    """On the wire: a raw subscription receives the message object published by rclpy (its
    exact size: what a bag holds, what rosbags reads) and the codec's bytes published raw; equal
    but for the padding, and both read back to the same value by the codec and the general path."""
    rng = np.random.default_rng(11)
    value = make(rng)
    codec = make_codec()
    got = wire_bytes(msg_type, [to_msg(value), codec.encode(value)])
    wire_object, wire_codec = got
    msg = to_msg(value)
    pad, size = padding(msg, len(serialize_message(msg)))
    assert len(wire_object) == len(wire_codec) == size
    keep = np.setdiff1d(np.arange(size), pad)
    assert np.array_equal(np.frombuffer(wire_object, np.uint8)[keep], np.frombuffer(wire_codec, np.uint8)[keep])
    expected = from_msg(msg)       # the value as the message carries it (times in ns)
    for data in got:
        same(make_codec().decode(data), expected)
        same(from_msg(deserialize_message(data, msg_type)), expected)


def test_prepared_layouts_are_kept_and_the_others_are_the_last_few_seen(monkeypatch):
    """``prepare`` makes a shape's layout before its first message and keeps it for the codec's
    life, however many other shapes come; of the shapes not prepared the codec keeps the last
    few (_KEPT) only: a shape seen again after more than that is laid out anew."""
    import smooth_constraint_control.node_support.bound_codecs as bc
    made = []
    layout_of = bc.layout_of
    monkeypatch.setattr(bc, "layout_of", lambda *a, **kw: made.append(1) or layout_of(*a, **kw))
    codec = bc.force_preview_codec()
    ids = ("contact_normal",)

    def encode(points):
        codec.encode(ForceLimitPreview(0.0, ids, np.arange(points) * 0.1, np.ones((points, 1))))

    for points in range(1, 7):
        codec.prepare(ids, points)
    assert len(made) == 6
    for points in range(7, 7 + 2 * bc._KEPT):   # more unprepared shapes than are kept
        encode(points)
    made.clear()
    for points in range(1, 7):
        encode(points)
    assert made == []
    encode(7)                                   # unprepared, long ago: laid out again
    assert made == [1]
