"""ROS messages of the topic contract <-> the core values of :mod:`.bounds`.

Imports message packages only (no rclpy), so the conversions are tested without a ROS graph.
``*_from_msg`` validates and raises :class:`MessageError` saying what is wrong (empty, NaN/inf,
``joint_names`` length ≠ values length, non-increasing ``time_from_start``); the nodes log it
and keep their last good value. A message with points but no ids is valid: nothing to constrain
(e.g. the obstacle preview of a scenario without obstacles).
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Transform, Twist, Vector3
from trajectory_msgs.msg import (JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory,
                                 MultiDOFJointTrajectoryPoint)

from .bounds import ForceLimitPreview, ObstaclePreview, SmoothedForceLimits, SmoothedObstacles

WORLD_FRAME = "world"


class MessageError(ValueError):
    """A message of the contract that cannot be used; the text says why."""


# -- time ------------------------------------------------------------------------------------------
def time_parts(t: float) -> tuple[int, int]:
    """(sec, nanosec) of the Time / Duration message carrying t [s]: the nearest nanosecond."""
    return divmod(int(round(t * 1e9)), 1_000_000_000)


def time_to_msg(t: float) -> Time:
    sec, nanosec = time_parts(t)
    return Time(sec=sec, nanosec=nanosec)


def time_from_msg(msg: Time) -> float:
    return msg.sec + msg.nanosec * 1e-9


def duration_to_msg(t: float) -> Duration:
    ns = int(round(t * 1e9))
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def duration_from_msg(msg: Duration) -> float:
    return msg.sec + msg.nanosec * 1e-9


# -- validation ------------------------------------------------------------------------------------
def _check_ids(names, what: str) -> tuple[str, ...]:
    """Ids may be empty (no obstacle, no bound: a valid "nothing to constrain now")."""
    ids = tuple(names)
    if len(set(ids)) != len(ids):
        raise MessageError(f"{what}: duplicate ids in joint_names {list(ids)}")
    return ids


def _check_times(times: np.ndarray, what: str) -> np.ndarray:
    if len(times) == 0:
        raise MessageError(f"{what}: no points")
    if not np.all(np.isfinite(times)):
        raise MessageError(f"{what}: time_from_start is not finite")
    if np.any(np.diff(times) <= 0):
        raise MessageError(f"{what}: time_from_start is not strictly increasing")
    return times


def _check_finite(a: np.ndarray, what: str, field_name: str) -> np.ndarray:
    if not np.all(np.isfinite(a)):
        raise MessageError(f"{what}: {field_name} contains NaN or inf")
    return a


def _rows(points, attr: str, n: int, what: str, required: bool = True) -> np.ndarray | None:
    rows = []
    for j, p in enumerate(points):
        vals = list(getattr(p, attr))
        if not vals and not required:
            return None
        if len(vals) != n:
            raise MessageError(f"{what}: point {j} has {len(vals)} {attr} for {n} joint_names")
        rows.append(vals)
    return _check_finite(np.array(rows, dtype=float).reshape(len(points), n), what, attr)


# -- force limits: JointTrajectory ----------------------------------------------------------------
def _joint_trajectory(stamp, ids, times, positions, velocities=None) -> JointTrajectory:
    msg = JointTrajectory()
    msg.header.stamp = time_to_msg(stamp)
    msg.header.frame_id = WORLD_FRAME
    msg.joint_names = list(ids)
    for j, t in enumerate(times):
        pt = JointTrajectoryPoint()
        pt.positions = [float(x) for x in positions[j]]
        if velocities is not None:
            pt.velocities = [float(x) for x in velocities[j]]
        pt.time_from_start = duration_to_msg(float(t))
        msg.points.append(pt)
    return msg


def force_preview_to_msg(p: ForceLimitPreview) -> JointTrajectory:
    return _joint_trajectory(p.stamp, p.ids, p.times, p.values)


def force_preview_from_msg(msg: JointTrajectory) -> ForceLimitPreview:
    what = "force_limit_preview"
    ids = _check_ids(msg.joint_names, what)
    times = _check_times(np.array([duration_from_msg(p.time_from_start) for p in msg.points]), what)
    values = _rows(msg.points, "positions", len(ids), what)
    return ForceLimitPreview(time_from_msg(msg.header.stamp), ids, times, values)


def smoothed_force_to_msg(s: SmoothedForceLimits) -> JointTrajectory:
    return _joint_trajectory(s.stamp, s.ids, s.times, s.values, s.rates)


def smoothed_force_from_msg(msg: JointTrajectory) -> SmoothedForceLimits:
    what = "smoothed_force_limits"
    ids = _check_ids(msg.joint_names, what)
    times = _check_times(np.array([duration_from_msg(p.time_from_start) for p in msg.points]), what)
    values = _rows(msg.points, "positions", len(ids), what)
    rates = _rows(msg.points, "velocities", len(ids), what, required=False)
    return SmoothedForceLimits(time_from_msg(msg.header.stamp), ids, times, values,
                               np.zeros_like(values) if rates is None else rates)


# -- obstacles: MultiDOFJointTrajectory -----------------------------------------------------------
def _vec(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _multidof(stamp, ids, times, positions, velocities=None, accelerations=None):
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = time_to_msg(stamp)
    msg.header.frame_id = WORLD_FRAME
    msg.joint_names = list(ids)
    for j, t in enumerate(times):
        pt = MultiDOFJointTrajectoryPoint()
        pt.transforms = [Transform(translation=_vec(x)) for x in positions[j]]
        if velocities is not None:
            pt.velocities = [Twist(linear=_vec(x)) for x in velocities[j]]
        if accelerations is not None:
            pt.accelerations = [Twist(linear=_vec(x)) for x in accelerations[j]]
        pt.time_from_start = duration_to_msg(float(t))
        msg.points.append(pt)
    return msg


def _xyz_rows(points, attr: str, n: int, what: str, required: bool = True):
    rows = []
    for j, p in enumerate(points):
        items = list(getattr(p, attr))
        if not items and not required:
            return None
        if len(items) != n:
            raise MessageError(f"{what}: point {j} has {len(items)} {attr} for {n} joint_names")
        vecs = [it.translation if attr == "transforms" else it.linear for it in items]
        rows.append([[v.x, v.y, v.z] for v in vecs])
    return _check_finite(np.array(rows, dtype=float).reshape(len(points), n, 3), what, attr)


def obstacle_preview_to_msg(p: ObstaclePreview) -> MultiDOFJointTrajectory:
    return _multidof(p.stamp, p.ids, p.times, p.positions)


def obstacle_preview_from_msg(msg: MultiDOFJointTrajectory) -> ObstaclePreview:
    what = "obstacle_preview"
    ids = _check_ids(msg.joint_names, what)
    times = _check_times(np.array([duration_from_msg(p.time_from_start) for p in msg.points]), what)
    return ObstaclePreview(time_from_msg(msg.header.stamp), ids, times,
                           _xyz_rows(msg.points, "transforms", len(ids), what))


def smoothed_obstacles_to_msg(s: SmoothedObstacles) -> MultiDOFJointTrajectory:
    return _multidof(s.stamp, s.ids, s.times, s.positions, s.velocities, s.accelerations)


def smoothed_radii_to_msg(s: SmoothedObstacles) -> JointTrajectory | None:
    if s.radii is None:
        return None
    return _joint_trajectory(s.stamp, s.ids, s.times, s.radii, s.radius_rates)


def smoothed_obstacles_from_msg(msg: MultiDOFJointTrajectory,
                                radii: JointTrajectory | None = None) -> SmoothedObstacles:
    """The smoothed obstacles; with the radii message when the 3-D formulation publishes one."""
    what = "smoothed_obstacles"
    ids = _check_ids(msg.joint_names, what)
    times = _check_times(np.array([duration_from_msg(p.time_from_start) for p in msg.points]), what)
    n = len(ids)
    pos = _xyz_rows(msg.points, "transforms", n, what)
    vel = _xyz_rows(msg.points, "velocities", n, what, required=False)
    acc = _xyz_rows(msg.points, "accelerations", n, what, required=False)
    r = rr = None
    if radii is not None:
        rs = smoothed_force_from_msg(radii)  # same layout: positions = r̄, velocities = ṙ
        if rs.ids != ids:
            raise MessageError(f"smoothed_obstacle_radii: ids {list(rs.ids)} differ from {list(ids)}")
        if not (len(rs.times) == len(times) and np.allclose(rs.times, times)
                and math.isclose(rs.stamp, time_from_msg(msg.header.stamp), abs_tol=1e-9)):
            raise MessageError("smoothed_obstacle_radii: stamp or times differ from smoothed_obstacles")
        r, rr = rs.values, rs.rates
    zeros = np.zeros_like(pos)
    return SmoothedObstacles(time_from_msg(msg.header.stamp), ids, times, pos,
                             zeros if vel is None else vel, zeros if acc is None else acc, r, rr)


# -- the values as a subscriber receives them, without building the messages ---------------------
def _durations_as_sent(times, what: str) -> np.ndarray:
    """``duration_from_msg(duration_to_msg(t))`` for each t, bit for bit (the same integer
    nanoseconds, then sec + nanosec·1e-9 in float64), with from_msg's checks (non-empty, finite,
    strictly increasing after the rounding)."""
    times = np.asarray(times, float)
    if not np.all(np.isfinite(times)):
        raise MessageError(f"{what}: time_from_start is not finite")
    ns = np.rint(times * 1e9).astype(np.int64)
    return _check_times((ns // 1_000_000_000).astype(float)
                        + (ns % 1_000_000_000).astype(float) * 1e-9, what)


def stamp_as_sent(t: float) -> float:
    """``time_from_msg(time_to_msg(t))`` without building the message (the same integers, the
    same float sum), and the message's own error for a stamp outside its int32 seconds."""
    sec, nanosec = time_parts(t)
    if not -2**31 <= sec < 2**31:
        return time_from_msg(time_to_msg(t))
    return sec + nanosec * 1e-9


def _finite(a, shape, what: str, field_name: str) -> np.ndarray:
    return _check_finite(np.array(a, dtype=float).reshape(shape), what, field_name)


#: per value type: the message's name (for errors), and per array field its trailing shape after
#: (points, ids) and the message field it travels in
_AS_RECEIVED = {
    ForceLimitPreview: ("force_limit_preview", (("values", (), "positions"),)),
    SmoothedForceLimits: ("smoothed_force_limits", (("values", (), "positions"),
                                                    ("rates", (), "velocities"))),
    ObstaclePreview: ("obstacle_preview", (("positions", (3,), "transforms"),)),
    SmoothedObstacles: ("smoothed_obstacles", (("positions", (3,), "transforms"),
                                               ("velocities", (3,), "velocities"),
                                               ("accelerations", (3,), "accelerations"))),
}


def as_received(value):
    """What the subscriber's ``*_from_msg(*_to_msg(value))`` gives, computed directly: stamps and
    times rounded to the nanoseconds the messages carry, the float64 arrays copied, the same
    finiteness check. The in-process loop (closed_loop.py) uses it; test_bound_msgs checks it
    against the message round trip, bit for bit. A SmoothedObstacles comes back without radii
    (they travel in their own message: :func:`radii_as_received`)."""
    kind = type(value)
    if kind not in _AS_RECEIVED:
        raise TypeError(f"as_received: no message for {kind.__name__}")
    what, arrays = _AS_RECEIVED[kind]
    shape = (len(value.times), len(value.ids))
    return kind(stamp_as_sent(value.stamp), value.ids, _durations_as_sent(value.times, what),
                *(_finite(getattr(value, name), shape + tail, what, field_name)
                  for name, tail, field_name in arrays))


def radii_as_received(s: SmoothedObstacles) -> SmoothedForceLimits | None:
    """``smoothed_force_from_msg(smoothed_radii_to_msg(s))`` computed directly (None: no radii)."""
    if s.radii is None:
        return None
    rates = np.zeros_like(s.radii) if s.radius_rates is None else s.radius_rates
    return as_received(SmoothedForceLimits(s.stamp, s.ids, s.times, s.radii, rates))
