"""The labelled effort command as bytes (node_support.command_codec: the controller's publish, the
sim's raw subscription) against rclpy and contract.command_msgs: the bytes of rclpy's
serialization of ``command_to_msg`` but CDR's padding, read back as ``command_from_msg`` reads
the message (τ bit for bit, the same stamp), for stamps of 1 to 9 digits of seconds; every other
shape of command is left to the general path (None), and what the codec does not cover is
encoded the general way."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # noqa: E402

from smooth_constraint_control.contract.command_msgs import (command_from_msg,  # noqa: E402
                                                             command_label, command_to_msg)
from smooth_constraint_control.node_support.cdr_layout import padding  # noqa: E402
from smooth_constraint_control.node_support.command_codec import CommandCodec  # noqa: E402

N = 7


def _stamps(rng):
    """Stamps on the 1 ms grid and off it, with 1 to 9 digits of seconds."""
    out = [0.0, 0.001, 3.004, 9.999, 10.0, 99.999999999, 123.456]
    for digits in range(1, 10):
        out += list(rng.uniform(10 ** (digits - 1), 10 ** digits, 4))
        out += [round(float(rng.uniform(0, 10 ** digits)), 3)]
    return out


def test_encode_is_rclpys_serialization_but_padding():
    rng = np.random.default_rng(1)
    codec = CommandCodec(N)
    for stamp in _stamps(rng):
        tau = rng.normal(size=N) * 50
        msg = command_to_msg(tau, stamp)
        want = serialize_message(msg)
        pad, size = padding(msg, len(want))
        got = codec.encode(tau, stamp)
        assert len(got) == size, stamp
        keep = np.ones(size, bool)
        keep[np.asarray(pad, dtype=np.int64)] = False
        a, b = np.frombuffer(got, np.uint8), np.frombuffer(want[:size], np.uint8)
        assert np.array_equal(a[keep], b[keep]), stamp
        back = deserialize_message(got, Float64MultiArray)
        assert back.layout.dim[0].label == msg.layout.dim[0].label
        assert np.asarray(back.data).tobytes() == tau.tobytes()


def test_decode_reads_as_command_from_msg():
    rng = np.random.default_rng(2)
    codec = CommandCodec(N)
    for stamp in _stamps(rng):
        tau = rng.normal(size=N) * 50
        data = serialize_message(command_to_msg(tau, stamp))
        got_tau, got_stamp = codec.decode(data)
        want_tau, want_stamp = command_from_msg(deserialize_message(data, Float64MultiArray), N)
        assert got_tau.tobytes() == want_tau.tobytes()
        assert got_stamp == want_stamp, stamp
        assert codec.decode(codec.encode(tau, stamp))[1] == want_stamp


def test_a_non_finite_torque_is_read_and_left_to_the_readers_check():
    codec = CommandCodec(N)
    tau = np.ones(N)
    tau[3] = np.nan
    got, stamp = codec.decode(codec.encode(tau, 1.0))
    assert np.isnan(got[3]) and stamp == 1.0


def _msg(label="joints@1.000000000", data=None, dims=1, offset=0):
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label=label, size=N, stride=N) for _ in range(dims)]
    m.layout.data_offset = offset
    m.data = list(np.ones(N) if data is None else data)
    return m


@pytest.mark.parametrize("msg", [
    _msg(label="joints"),                                  # unlabelled
    _msg(label="joints@1.5"),                              # not 9 digits of nanoseconds
    _msg(label="joints@1x000000000"),
    _msg(label="joints@01.000000000x"),
    _msg(label="jointz@1.000000000"),
    _msg(label="joints@1234567890.000000000"),            # 10 digits of seconds: general path
    _msg(data=np.ones(N - 1)),                             # another length
    _msg(data=np.ones(N + 1)),
    _msg(dims=2),
    _msg(offset=3),
], ids=["unlabelled", "short_ns", "no_dot", "trailing", "prefix", "ten_digits", "short", "long",
        "two_dims", "data_offset"])
def test_other_shapes_are_left_to_the_general_path(msg):
    data = serialize_message(msg)
    assert CommandCodec(N).decode(data) is None
    command_label(msg)      # (the general path still reads it)


def test_garbage_and_truncated_bytes_are_left_to_the_general_path():
    codec = CommandCodec(N)
    data = codec.encode(np.ones(N), 2.5)
    assert codec.decode(data[:-1]) is None and codec.decode(data + b"\0") is None
    assert codec.decode(b"") is None and codec.decode(b"\0" * 11) is None
    rng = np.random.default_rng(3)
    for _ in range(200):
        junk = bytes(rng.integers(0, 256, len(data), dtype=np.uint8))
        assert codec.decode(junk) is None


def test_what_the_codec_does_not_cover_is_encoded_the_general_way():
    """rclpy's serialization, byte for byte but CDR's padding (whatever the serializer's buffer
    held: it differs from one serialization to the next, so two of them may differ there)."""
    codec = CommandCodec(N)
    for tau, stamp in ((np.ones(N), None), (np.ones(N - 2), 1.0), (np.ones(N), 2.0e9)):
        msg = command_to_msg(tau, stamp)
        got, want = codec.encode(tau, stamp), serialize_message(msg)
        pad, size = padding(msg, len(want))
        keep = np.ones(len(want), bool)
        keep[np.asarray(pad, dtype=np.int64)] = False
        keep[size:] = False             # (serialize_message's size estimate beyond the content)
        assert len(got) == len(want), stamp
        a, b = np.frombuffer(got, np.uint8), np.frombuffer(want, np.uint8)
        assert np.array_equal(a[keep], b[keep]), stamp
        back = deserialize_message(got, Float64MultiArray)
        assert back.layout.dim[0].label == msg.layout.dim[0].label
        assert np.asarray(back.data).tobytes() == np.asarray(tau).tobytes()
