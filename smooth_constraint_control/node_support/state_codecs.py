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
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from smooth_constraint_control.contract.bound_msgs import WORLD_FRAME, time_to_msg

from .cdr_layout import Markers, SlotReader, SlotWriter, layout_of

FIELDS = ("position", "velocity", "effort")


class StampedCodec:
    """A message whose only varying content is its stamp and some float64 fields, through one
    :class:`~.cdr_layout.Layout` found from ``msg`` built with the marker values ``arrays`` and
    ``stamp``: :meth:`encode` writes (stamp, *fields) in place, :meth:`decode` reads them back or
    gives None for bytes of another shape."""

    def __init__(self, msg, arrays: dict[str, np.ndarray], stamp: float):
        self.fields = tuple(arrays)
        self.layout = layout_of(msg, arrays, {"stamp": [stamp]})
        #: ``encode(ns, *values) -> bytes``: the bytes of the message stamped ``ns`` [integer ns]
        #: with these field values (``SlotWriter.stamped``: written in place, copied out)
        self.encode = SlotWriter(self.layout).stamped("stamp", self.fields)
        #: ``decode(data) -> (stamp as time_from_msg gives it, *fields) | None`` (None: bytes
        #: not of this codec's shape; ``SlotReader.stamped``: the values of ``Layout.decode``)
        self.decode = SlotReader(self.layout).stamped("stamp", self.fields)


class JointStateCodec(StampedCodec):
    """JointState of these names (no frame_id) <-> (stamp, position, velocity, effort)."""

    def __init__(self, names: Sequence[str]):
        m = Markers()
        t = float(m.seconds(1)[0])
        arrays = {k: m.floats(len(names)) for k in FIELDS}
        msg = JointState()
        msg.header.stamp = time_to_msg(t)
        msg.name = list(names)
        for k, v in arrays.items():
            setattr(msg, k, v.tolist())
        super().__init__(msg, arrays, t)


class WrenchCodec(StampedCodec):
    """WrenchStamped in the world frame <-> (stamp, force, torque)."""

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
        super().__init__(msg, arrays, t)


class ClockCodec(StampedCodec):
    """A Clock message from integer nanoseconds (``encode(ns)``)."""

    def __init__(self):
        t = float(Markers().seconds(1)[0])
        super().__init__(Clock(clock=time_to_msg(t)), {}, t)
