"""The controller's messages <-> core values (message packages only, no rclpy).

``/joint_states`` in (:func:`state_from_msg`: names mapped to the URDF order, every problem
named; :func:`state_from_arrays` for the bytes node_support.state_codecs reads), ``/contact_wrench`` in (:func:`normal_force_from_msg`, :func:`normal_force`), ``/whole_body_controller/diagnostics``
out (:func:`diagnostics_msg`). The smoothed bounds and the commands use the contract's
conversions (``contract.bound_msgs``, ``contract.command_msgs``).
"""

from __future__ import annotations

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from smooth_constraint_control.contract.bound_msgs import WORLD_FRAME, time_from_msg
from smooth_constraint_control.qp_support import fixed_order as fo

from .bound_inputs import ERROR, OK, WARN, Issue
from .lockstep import PendingState

LEVEL_BYTES = {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN, ERROR: DiagnosticStatus.ERROR}


def implausible(q: np.ndarray, qd: np.ndarray, joint_names, limits, cfg) -> str:
    """'' if the state is physically plausible, else why not: a velocity beyond (1 +
    ``state_velocity_margin``) x its limit, a position beyond its limits by more than
    ``state_position_margin`` (a finite but absurd state must not be believed)."""
    v = np.abs(qd) / (limits.qd_max * (1.0 + cfg.state_velocity_margin))
    if np.count_nonzero(v > 1.0):        # (count_nonzero: the cheapest "any" on a few joints)
        j = int(np.argmax(v))
        return (f"joint_states: {joint_names[j]} velocity {qd[j]:.4g} rad/s beyond its limit "
                f"{limits.qd_max[j]:g} rad/s (x {1 + cfg.state_velocity_margin:g})")
    m = cfg.state_position_margin
    out = np.maximum(limits.q_min - m - q, q - limits.q_max - m)
    if np.count_nonzero(out > 0.0):
        j = int(np.argmax(out))
        return (f"joint_states: {joint_names[j]} position {q[j]:.4g} rad beyond its limits "
                f"[{limits.q_min[j]:g}, {limits.q_max[j]:g}] rad by more than {m:g} rad")
    return ""


def state_from_msg(msg: JointState, joint_names: list[str], arrived: float, limits=None,
                   cfg=None) -> PendingState:
    """The state of a ``/joint_states`` message in URDF joint order; ``bad`` says why it cannot
    be used (missing names, wrong lengths, NaN/inf, implausible with ``limits`` and ``cfg``),
    extra and reordered names are WARN issues."""
    stamp = time_from_msg(msg.header.stamp)
    issues = []
    names = list(msg.name)
    n = len(names)

    def bad(why: str) -> PendingState:
        return PendingState(stamp, None, None, arrived,
                            issues + [Issue(ERROR, "joint_states", why + "; safe command")], why)

    if len(msg.position) != n or len(msg.velocity) != n or (len(msg.effort) not in (0, n)):
        return bad(f"joint_states: {n} names, {len(msg.position)} positions, "
                   f"{len(msg.velocity)} velocities, {len(msg.effort)} efforts")
    if len(set(names)) != n:
        return bad("joint_states: duplicate joint names")
    missing = [j for j in joint_names if j not in names]
    if missing:
        return bad(f"joint_states: missing joints {missing}")
    extra = [j for j in names if j not in joint_names]
    if extra:
        issues.append(Issue(WARN, "joint_states_extra", f"joint_states: extra joints {extra} ignored"))
    idx = [names.index(j) for j in joint_names]
    if idx != list(range(len(joint_names))):
        issues.append(Issue(WARN, "joint_states_order", "joint_states: names not in URDF order; "
                                                        "mapped by name"))
    return state_from_arrays(stamp, np.asarray(msg.position, float)[idx],
                             np.asarray(msg.velocity, float)[idx], joint_names, arrived, limits,
                             cfg, issues)


def state_from_arrays(stamp: float, q: np.ndarray, qd: np.ndarray, joint_names: list[str],
                      arrived: float, limits=None, cfg=None, issues=()) -> PendingState:
    """The state of q, q̇ in URDF joint order (of a message already mapped, or read by
    node_support.state_codecs from bytes with the URDF's names): ``bad`` on NaN/inf or an
    implausible state (with ``limits`` and ``cfg``)."""
    issues = list(issues)
    why = ""
    # fast path: a finite sum of squares means every entry is finite (else each is checked)
    if not math.isfinite(q.dot(q) + qd.dot(qd)) \
            and not (np.isfinite(q).all() and np.isfinite(qd).all()):
        why = "joint_states: NaN or inf in position/velocity"
    elif limits is not None:
        why = implausible(q, qd, joint_names, limits, cfg)
    if why:
        return PendingState(stamp, None, None, arrived,
                            issues + [Issue(ERROR, "joint_states", why + "; safe command")], why)
    return PendingState(stamp, q, qd, arrived, issues)


def normal_force(force: np.ndarray, normal: np.ndarray, frame: str = WORLD_FRAME
                 ) -> tuple[float | None, Issue | None]:
    """The measured force (on the robot, in ``frame``) along the contact normal, or None and why
    not (NaN/inf, a frame other than the world's)."""
    if not math.isfinite(force.dot(force)) and not np.all(np.isfinite(force)):
        return None, Issue(WARN, "contact_wrench", "contact_wrench: NaN or inf; ignored")
    if frame not in (WORLD_FRAME, ""):
        return None, Issue(WARN, "contact_wrench",
                           f"contact_wrench: frame '{frame}' is not '{WORLD_FRAME}'; ignored")
    return fo.dot(force, normal / fo.norm(normal)), None


def normal_force_from_msg(msg: WrenchStamped, normal: np.ndarray) -> tuple[float | None, Issue | None]:
    """:func:`normal_force` of a ``/contact_wrench`` message."""
    f = msg.wrench.force
    return normal_force(np.array([f.x, f.y, f.z]), normal, msg.header.frame_id)


def diagnostics_msg(now, robot_name: str, level: int, message: str, values: dict) -> DiagnosticArray:
    """One ``whole_body_controller`` status; ``now`` is the node clock's Time message."""
    msg = DiagnosticArray()
    msg.header.stamp = now
    st = DiagnosticStatus(level=LEVEL_BYTES[level], name="whole_body_controller",
                          hardware_id=robot_name, message=message)
    st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
    msg.status = [st]
    return msg


def diagnostics_values(stamp: float, result, window: list, counters, active: list[str],
                       measured_force: float) -> dict[str, str]:
    """The key/values of a diagnostics message: this tick, the window since the last one, the
    controller's counters."""
    values = {
        "stamp": f"{stamp:.6f}",
        "status": result.status,
        "fallback": result.fallback,
        "solve_time_us": f"{result.solve_time * 1e6:.1f}",
        "solve_time_max_us": f"{max(r.solve_time for r in window) * 1e6:.1f}",
        "tick_time_max_us": f"{max(r.tick_time for r in window) * 1e6:.1f}",
        "iterations": str(result.iterations),
        "slack_max": f"{max(r.slack_max for r in window):.3e}",
        "active": ",".join(active),
        "ticks": str(counters.ticks), "hard_failures": str(counters.hard_failures),
        "slack_used": str(counters.slack_used), "safe_commands": str(counters.safe_commands),
        "measured_normal_force": f"{measured_force:.3f}",
    }
    if counters.late_states:    # real time only: lockstep answers no state late
        values["late_states"] = str(counters.late_states)
    for oid, d in result.min_distance.items():
        values[f"min_distance[{oid}]"] = f"{d:.5f}"
    if result.forces is not None and len(result.forces):
        values["qp_contact_force"] = ",".join(f"{x:.3f}" for x in result.forces.ravel())
    return values
