"""Messages the sim_bridge publishes, built from the world's state (message packages only, no rclpy).

Stamps are sim time. ``/joint_states``: names and order of the URDF's actuated joints; position,
velocity now and the effort applied during the last step. ``/contact_wrench``: the force on the
robot in the world frame (``frame_id = "world"``), torque about the tool point in world axes.
``/robot_markers``: the links' shapes (sim_bridge/link_shapes.py) at their poses, frame ``world``.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from smooth_constraint_control.contract.bound_msgs import WORLD_FRAME, time_to_msg

from .link_shapes import BOX, CYLINDER, MESH, ROBOT_RGBA, SPHERE, LinkShape
from .world import ContactWrench

_MARKER_TYPE = {SPHERE: Marker.SPHERE, CYLINDER: Marker.CYLINDER, BOX: Marker.CUBE,
                MESH: Marker.MESH_RESOURCE}


def clock_msg(t: float) -> Clock:
    return Clock(clock=time_to_msg(t))


def joint_state_msg(t: float, names: Sequence[str], q: np.ndarray, qd: np.ndarray,
                    effort: np.ndarray) -> JointState:
    msg = JointState()
    msg.header.stamp = time_to_msg(t)
    msg.name = list(names)
    msg.position = q.tolist()
    msg.velocity = qd.tolist()
    msg.effort = effort.tolist()
    return msg


def wrench_msg(t: float, w: ContactWrench) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp = time_to_msg(t)
    msg.header.frame_id = WORLD_FRAME
    f, m = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z = (float(x) for x in w.force)
    m.x, m.y, m.z = (float(x) for x in w.torque)
    return msg


#: [s] a robot marker's lifetime: a viewer drops the arm this long after its last sample (a
#: stopped sim, another robot's bag next), never between two samples at markers_rate
ROBOT_MARKER_LIFETIME = 1.0


def robot_markers_msg(t: float, shapes: Sequence[LinkShape], poses: np.ndarray) -> MarkerArray:
    """The robot's shapes at ``poses`` ((n, 7): position, quaternion x y z w) as markers in
    ``world`` stamped t, namespace ``robot/<geometry>``, ids in the shapes' order, each living
    ROBOT_MARKER_LIFETIME; a mesh is a MESH_RESOURCE of its file URI, in the robot's colour (not
    the mesh's own materials)."""
    arr = MarkerArray()
    for k, (shape, pose) in enumerate(zip(shapes, poses)):
        m = Marker()
        m.header.frame_id = WORLD_FRAME
        m.header.stamp = time_to_msg(t)      # one Time each: a shared one is one object
        m.ns, m.id, m.type, m.action = f"robot/{shape.name}", k, _MARKER_TYPE[shape.kind], Marker.ADD
        p, o = m.pose.position, m.pose.orientation
        p.x, p.y, p.z, o.x, o.y, o.z, o.w = (float(v) for v in pose)
        m.scale.x, m.scale.y, m.scale.z = shape.scale
        m.color.r, m.color.g, m.color.b, m.color.a = ROBOT_RGBA
        m.mesh_resource = shape.mesh
        m.lifetime = Duration(sec=int(ROBOT_MARKER_LIFETIME),
                              nanosec=int(round(ROBOT_MARKER_LIFETIME % 1.0 * 1e9)))
        arr.markers.append(m)
    return arr


def diagnostics_msg(t: float, name: str, level: bytes, message: str, values: dict) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = time_to_msg(t)
    status = DiagnosticStatus(level=level, name=name, message=message,
                              hardware_id="mujoco")
    status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    msg.status = [status]
    return msg


OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
