"""The sim's per-step state messages as serialized bytes, through a :class:`~.cdr_layout.Layout`
each: what the sim writes every step (``publish(bytes)``) and the controller reads from its raw
subscriptions, without the message objects.

``/joint_states`` (sensor_msgs/JointState) of one robot's joint names, :class:`JointStateCodec`:

- :meth:`JointStateCodec.encode`: the bytes of a JointState with these names (URDF order), an
  empty ``frame_id``, the stamp and position / velocity / effort: equal to rclpy's serialization
  of that message but CDR's padding (zeros here; test/test_sim_state_codec.py);
- :meth:`JointStateCodec.decode`: (stamp [s], position, velocity, effort) of bytes of exactly
  that shape (the same names in the same order, every array of the names' length, empty
  ``frame_id``), equal bit for bit to what ``deserialize_message`` gives; None for any other
  bytes, which the reader then takes the general way (``deserialize_message`` and its own checks).

``/contact_wrench`` (geometry_msgs/WrenchStamped in ``frame_id`` world), :class:`WrenchCodec`:
the same two ways with (stamp, force, torque); another frame is not of its shape.
``/clock`` (rosgraph_msgs/Clock), :class:`ClockCodec`: written only (its readers are rclpy's
time sources and the recorder).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from rclpy.serialization import serialize_message
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from smooth_constraint_control.contract.bound_msgs import WORLD_FRAME, time_to_msg

from .cdr_layout import Layout, Markers, SlotWriter, padding

FIELDS = ("position", "velocity", "effort")


def _layout(msg, floats: dict, stamp: float) -> Layout:
    """The layout of ``msg`` (built with the marker values ``floats`` and ``stamp``)."""
    data = serialize_message(msg)
    pad, size = padding(msg, len(data))
    return Layout(data[:size], floats, {"stamp": [stamp]}, pad)


class JointStateCodec:
    def __init__(self, names: Sequence[str]):
        m = Markers()
        t = float(m.seconds(1)[0])
        arrays = {k: m.floats(len(names)) for k in FIELDS}
        msg = JointState()
        msg.header.stamp = time_to_msg(t)
        msg.name = list(names)
        for k, v in arrays.items():
            setattr(msg, k, v.tolist())
        self.layout = _layout(msg, arrays, t)
        self._writer = SlotWriter(self.layout)

    def encode(self, ns: int, position: np.ndarray, velocity: np.ndarray,
               effort: np.ndarray) -> bytes:
        """The bytes of the message stamped ``ns`` [integer ns] with these arrays."""
        w = self._writer
        w.time("stamp", ns)
        w.floats("position", position)
        w.floats("velocity", velocity)
        w.floats("effort", effort)
        return w.bytes()

    def decode(self, data: bytes) -> tuple[float, np.ndarray, np.ndarray, np.ndarray] | None:
        """(stamp as ``time_from_msg`` gives it, position, velocity, effort), or None when the
        bytes are not of this codec's shape."""
        got = self.layout.decode(data)
        if got is None:
            return None
        floats, times = got
        return float(times["stamp"][0]), floats["position"], floats["velocity"], floats["effort"]


class WrenchCodec:
    """WrenchStamped in the world frame <-> (stamp, force, torque) (module docstring)."""

    def __init__(self):
        m = Markers()
        t = float(m.seconds(1)[0])
        arrays = {"force": m.floats(3), "torque": m.floats(3)}
        msg = WrenchStamped()
        msg.header.stamp = time_to_msg(t)
        msg.header.frame_id = WORLD_FRAME
        for name, v in arrays.items():
            vec = getattr(msg.wrench, name)
            vec.x, vec.y, vec.z = (float(x) for x in v)
        self.layout = _layout(msg, arrays, t)
        self._writer = SlotWriter(self.layout)

    def encode(self, ns: int, force: np.ndarray, torque: np.ndarray) -> bytes:
        w = self._writer
        w.time("stamp", ns)
        w.floats("force", force)
        w.floats("torque", torque)
        return w.bytes()

    def decode(self, data: bytes) -> tuple[float, np.ndarray, np.ndarray] | None:
        got = self.layout.decode(data)
        if got is None:
            return None
        floats, times = got
        return float(times["stamp"][0]), floats["force"], floats["torque"]


class ClockCodec:
    """A Clock message from integer nanoseconds."""

    def __init__(self):
        t = float(Markers().seconds(1)[0])
        self._writer = SlotWriter(_layout(Clock(clock=time_to_msg(t)), {}, t))

    def encode(self, ns: int) -> bytes:
        self._writer.time("stamp", ns)
        return self._writer.bytes()
