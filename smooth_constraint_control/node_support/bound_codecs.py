"""The constraint bounds as serialized messages, written and read through a :class:`~.cdr_layout.Layout`
per shape: the smoothed bounds the smoother publishes (``publish(bytes)``) and the controller takes
from its raw subscriptions, every MPC step, with the 151-point plans; the raw previews the sim
publishes every MPC step (building and serializing the two messages took ~85-130 us of the sim's
1 ms step, the codecs' bytes ~10 us: benchmarks/sim_step.py).

- :meth:`BoundCodec.encode`: the bytes a publisher of ``to_msg(value)`` sends (padding aside),
  without building the message; a value outside the layout's reach (e.g. a negative time) gets
  the message itself, which ``publish`` takes as well;
- :meth:`BoundCodec.decode`: ``from_msg(deserialize_message(data))``, bit for bit, without the
  message objects; bytes of another shape, or values ``from_msg`` would refuse, take the general
  path, which raises its :class:`MessageError` (or one for bytes that do not deserialize).

One codec per message kind (:data:`SMOOTHED_OBSTACLES`, :data:`SMOOTHED_FORCE`,
:data:`FORCE_PREVIEW`, :data:`OBSTACLE_PREVIEW`): the layouts of
the last few shapes seen are kept (a live change of the horizon or the ids makes a new one);
:meth:`BoundCodec.prepare` makes one before its first message and keeps it.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Callable

import numpy as np
from rclpy.serialization import deserialize_message
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from smooth_constraint_control.contract import bound_msgs as bm
from smooth_constraint_control.contract.bounds import (ForceLimitPreview, ObstaclePreview,
                                                       SmoothedForceLimits, SmoothedObstacles)

from .cdr_layout import Layout, LayoutError, Markers, layout_of, times_ns

_KEPT = 4   # layouts per codec


class BoundCodec:
    """Serialized messages <-> one kind of smoothed bound (see the module docstring)."""

    def __init__(self, kind: type, msg_type: type, to_msg: Callable, from_msg: Callable,
                 arrays: dict[str, tuple[int, ...]]):
        self.kind, self.msg_type = kind, msg_type
        self._to_msg, self._from_msg = to_msg, from_msg
        self._arrays = arrays              # value field -> trailing shape after (points, ids)
        self._by_key: OrderedDict = OrderedDict()    # (ids, points) -> Layout (None: none for it)
        self._by_size: dict[int, list] = {}
        self._pinned: set = set()          # the keys made by prepare: never evicted

    # -- layouts -----------------------------------------------------------------------------
    def _layout(self, ids: tuple, points: int) -> Layout | None:
        """The layout of a message with these ids and points and every array field (None: the
        markers did not come out once each; the general path is taken for that shape)."""
        key = (ids, points)
        if key in self._by_key:
            self._by_key.move_to_end(key)
            return self._by_key[key]
        m = Markers()
        stamp, times = m.seconds(1), m.seconds(points)
        floats = {k: m.floats((points, len(ids), *tail)) for k, tail in self._arrays.items()}
        template = self.kind(float(stamp[0]), ids, times, *floats.values())
        msg = self._to_msg(template)
        try:
            layout = layout_of(msg, floats, {"stamp": stamp, "times": times})
        except LayoutError:
            layout = None
        self._by_key[key] = layout
        if layout is not None:
            self._by_size.setdefault(layout.size, []).append((key, layout))
        evictable = [k for k in self._by_key if k not in self._pinned]
        if len(evictable) > _KEPT:
            old_key = evictable[0]
            old = self._by_key.pop(old_key)
            if old is not None:
                self._by_size[old.size] = [e for e in self._by_size[old.size] if e[0] != old_key]
        return layout

    def prepare(self, ids, points: int) -> None:
        """Make the layout of this shape now (≈ 1 ms: not at the first message of the shape),
        kept for the codec's life (not one of the last few shapes seen)."""
        key = (tuple(ids), int(points))
        self._pinned.add(key)
        self._layout(*key)

    # -- writing -----------------------------------------------------------------------------
    def encode(self, value) -> bytes:
        layout = self._layout(tuple(value.ids), len(value.times))
        if layout is not None:
            try:
                ns = {"stamp": times_ns(value.stamp), "times": times_ns(value.times)}
            except ValueError:
                ns = None
            if ns is not None:
                return layout.encode({k: getattr(value, k) for k in self._arrays}, ns)
        return self._to_msg(value)   # no layout: the message itself (rclpy serializes it)

    # -- reading -----------------------------------------------------------------------------
    def decode(self, data: bytes):
        """The value ``from_msg`` gives for these bytes; MessageError as from_msg (or for bytes
        that are not a message of this type)."""
        for key, layout in self._by_size.get(len(data), ()):
            got = layout.decode(data)
            if got is not None:
                value = self._checked(key, *got)
                if value is not None:
                    return value
                break
        try:
            msg = deserialize_message(data, self.msg_type)
        except Exception as exc:  # noqa: BLE001 - any undecodable bytes are refused alike
            raise bm.MessageError(f"{self.msg_type.__name__}: cannot deserialize "
                                  f"{len(data)} bytes ({type(exc).__name__})") from None
        value = self._from_msg(msg)
        self._layout(tuple(value.ids), len(value.times))   # the next one of this shape is fast
        return value

    def _checked(self, key, floats: dict, times: dict):
        """The value of a layout's slots, or None when from_msg would refuse it (times not
        strictly increasing, NaN/inf)."""
        ids, points = key
        t = times["times"]
        if not np.all(np.diff(t) > 0) or not all(np.all(np.isfinite(a)) for a in floats.values()):
            return None
        return self.kind(float(times["stamp"][0]), ids, t,
                         *(floats[k].reshape((points, len(ids), *tail))
                           for k, tail in self._arrays.items()))


SMOOTHED_OBSTACLES = dict(kind=SmoothedObstacles, msg_type=MultiDOFJointTrajectory,
                          to_msg=bm.smoothed_obstacles_to_msg,
                          from_msg=bm.smoothed_obstacles_from_msg,
                          arrays={"positions": (3,), "velocities": (3,), "accelerations": (3,)})
SMOOTHED_FORCE = dict(kind=SmoothedForceLimits, msg_type=JointTrajectory,
                      to_msg=bm.smoothed_force_to_msg, from_msg=bm.smoothed_force_from_msg,
                      arrays={"values": (), "rates": ()})


def obstacles_codec() -> BoundCodec:
    return BoundCodec(**SMOOTHED_OBSTACLES)


def force_codec() -> BoundCodec:
    """Smoothed force limits, and the smoothed radii (the same message layout)."""
    return BoundCodec(**SMOOTHED_FORCE)


FORCE_PREVIEW = dict(kind=ForceLimitPreview, msg_type=JointTrajectory,
                     to_msg=bm.force_preview_to_msg, from_msg=bm.force_preview_from_msg,
                     arrays={"values": ()})
OBSTACLE_PREVIEW = dict(kind=ObstaclePreview, msg_type=MultiDOFJointTrajectory,
                        to_msg=bm.obstacle_preview_to_msg, from_msg=bm.obstacle_preview_from_msg,
                        arrays={"positions": (3,)})


def force_preview_codec() -> BoundCodec:
    return BoundCodec(**FORCE_PREVIEW)


def obstacle_preview_codec() -> BoundCodec:
    return BoundCodec(**OBSTACLE_PREVIEW)
