"""``/effort_controller/commands`` (std_msgs/Float64MultiArray, the ros2_control effort-controller
convention) <-> (τ, stamp).

Float64MultiArray has no header. So that a lockstep simulation can match a command to the state it
answers, the controller labels the array's single dimension ``"joints@<sec>.<nanosec>"`` with the
sim time of the ``/joint_states`` message it was computed from. A command without such a label
(any other client, e.g. a ros2_control-style forward command) has stamp None: the sim refuses it
unless its ``accept_unlabelled_commands`` is set.
"""

from __future__ import annotations

import re

import numpy as np
from builtin_interfaces.msg import Time
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from .bound_msgs import MessageError, time_from_msg, time_to_msg

LABEL_PREFIX = "joints"           # the dimension's label: joints, or joints@<sec>.<nanosec>
_LABEL = re.compile(rf"^{LABEL_PREFIX}@(\d+)\.(\d{{9}})$")


def command_to_msg(tau: np.ndarray, stamp: float | None) -> Float64MultiArray:
    msg = Float64MultiArray()
    label = LABEL_PREFIX
    if stamp is not None:
        t = time_to_msg(stamp)
        label = f"{LABEL_PREFIX}@{t.sec}.{t.nanosec:09d}"
    msg.layout.dim = [MultiArrayDimension(label=label, size=len(tau), stride=len(tau))]
    msg.data = [float(x) for x in tau]
    return msg


def command_label(msg: Float64MultiArray) -> float | None:
    """The stamp of the state a command answers (its ``joints@<sec>.<nanosec>`` label), or None."""
    if msg.layout.dim:
        m = _LABEL.match(msg.layout.dim[0].label)
        if m:
            return time_from_msg(Time(sec=int(m.group(1)), nanosec=int(m.group(2))))
    return None


def check_command(tau: np.ndarray, n: int) -> np.ndarray:
    """τ itself; MessageError on a wrong length or a NaN/inf value."""
    if tau.shape != (n,):
        raise MessageError(f"effort command: {tau.size} values for {n} joints")
    if not np.all(np.isfinite(tau)):
        raise MessageError("effort command: NaN or inf value")
    return tau


def command_from_msg(msg: Float64MultiArray, n: int) -> tuple[np.ndarray, float | None]:
    """(τ, stamp or None); MessageError on a wrong length or a NaN/inf value."""
    return check_command(np.array(msg.data, dtype=float), n), command_label(msg)
