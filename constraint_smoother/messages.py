"""The smoother's messages <-> core values (message packages only, no rclpy).

The previews in and the smoothed bounds out use the contract's conversions
(``contract.bound_msgs``); this module builds what is the smoother's own: the
``/constraints/markers`` spheres of the real and the smoothed obstacles, and its
``/constraint_smoother/diagnostics``.
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from visualization_msgs.msg import Marker, MarkerArray

from smooth_constraint_control.contract.bound_msgs import WORLD_FRAME, time_to_msg
from smooth_constraint_control.contract.bounds import ObstaclePreview, SmoothedObstacles

REAL_RGBA = (1.0, 0.2, 0.2, 0.6)
SMOOTHED_RGBA = (0.2, 0.4, 1.0, 0.3)


def _sphere(ns: str, k: int, stamp: float, centre, radius: float, rgba) -> Marker:
    m = Marker()
    m.header.frame_id = WORLD_FRAME
    m.header.stamp = time_to_msg(stamp)
    m.ns, m.id, m.type, m.action = ns, k, Marker.SPHERE, Marker.ADD
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in centre)
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = float(2 * radius)
    m.color.r, m.color.g, m.color.b, m.color.a = rgba
    return m


def markers_msg(s: SmoothedObstacles, preview: ObstaclePreview, radii) -> MarkerArray:
    """The real obstacle (the preview now) and the smoothed one (point 0) of each id, as spheres
    (namespaces ``real/<id>`` and ``smoothed/<id>``); ``radii`` are the raw radii per id."""
    arr = MarkerArray()
    raw = preview.at(s.stamp)
    for k, oid in enumerate(s.ids):
        r = radii[k]
        rs = s.radii[0, k] if s.radii is not None else r
        arr.markers.append(_sphere(f"real/{oid}", k, s.stamp, raw[preview.ids.index(oid)], r, REAL_RGBA))
        arr.markers.append(_sphere(f"smoothed/{oid}", k, s.stamp, s.positions[0, k], rs, SMOOTHED_RGBA))
    return arr


LEVELS = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR)


def diagnostics_msg(stamp: float, level: int, message: str, values: dict) -> DiagnosticArray:
    """One ``constraint_smoother`` status (level 0 OK, 1 WARN, 2 ERROR), stamped with sim time."""
    msg = DiagnosticArray()
    msg.header.stamp = time_to_msg(stamp)
    st = DiagnosticStatus(level=LEVELS[level], name="constraint_smoother",
                          hardware_id="constraint_smoother", message=message)
    st.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    msg.status = [st]
    return msg
