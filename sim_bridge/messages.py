"""Messages the sim_bridge publishes, built from the world's state (message packages only, no rclpy).

Stamps are sim time. ``/joint_states``: names and order of the URDF's actuated joints; position,
velocity now and the effort applied during the last step. ``/contact_wrench``: the force on the
robot in the world frame (``frame_id = "world"``), torque about the tool point in world axes.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from smooth_constraint_control.contract.bound_msgs import WORLD_FRAME, time_to_msg

from .world import ContactWrench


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


def diagnostics_msg(t: float, name: str, level: bytes, message: str, values: dict) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = time_to_msg(t)
    status = DiagnosticStatus(level=level, name=name, message=message,
                              hardware_id="mujoco")
    status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    msg.status = [status]
    return msg


OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
