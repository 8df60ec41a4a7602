"""The same URDF compiled by MuJoCo: one model source for simulation and control.

MuJoCo parses the robot's URDF (the one file Pinocchio also loads, as
:func:`.robot_description.prepared_urdf` gives it: meshes found on disk, locked joints welded);
this module only adds what a URDF cannot say: collision bits (no self-collision), one pure torque actuator per actuated joint (applied torque =
control, clamped at the URDF effort limit, no gain, bias, PD or gravity compensation), the time
step, and a site at each requested Pinocchio frame (e.g. the tool's contact frame), placed
from Pinocchio's frame placement so the two never drift apart. The world around the arm
(contact object, obstacles, solver settings) is added by ``sim_bridge``.
"""

from __future__ import annotations

import warnings
from typing import Sequence

import mujoco
import numpy as np
import pinocchio as pin

from smooth_constraint_control.contract.errors import ModelError

from .robot_description import prepared_urdf
from .robot_model import RobotModel


# Collision bits (MuJoCo collides geoms a, b iff a.contype & b.conaffinity or b.contype & a.conaffinity):
# robot geoms carry ROBOT_CONTYPE and no affinity, so the arm never collides with itself (MuJoCo's
# parent filter does not cover the base, which the URDF import fuses into the world body); a
# contact object must set conaffinity = ROBOT_CONTYPE to touch the arm.
ROBOT_CONTYPE = 2


def actuator_name(joint: str) -> str:
    """Name of the torque actuator driving ``joint``."""
    return f"{joint}_motor"


def site_name(frame: str) -> str:
    """Name of the MuJoCo site placed at Pinocchio frame ``frame``."""
    return f"{frame}_site"


def arm_spec(robot: RobotModel, *, timestep: float = 1e-3,
             frames: Sequence[str] = ()) -> mujoco.MjSpec:
    """An MjSpec of the robot's URDF with torque actuators and frame sites.

    Raises ModelError if MuJoCo cannot parse the URDF or a frame's parent body is absent.
    """
    prepared = prepared_urdf(robot.urdf_path, robot.package_dirs, robot.locked_joints,
                             for_mujoco=True)
    try:
        spec = mujoco.MjSpec.from_string(prepared.xml)
    except Exception as exc:  # noqa: BLE001 - MuJoCo's parser error, with the file named
        raise ModelError(f"{robot.urdf_path}: MuJoCo cannot load the URDF: {exc}") from None
    if prepared.left_out:
        warnings.warn(f"{robot.urdf_path}: collision meshes MuJoCo cannot read, left out of the "
                      f"simulation (the controller keeps them): {', '.join(prepared.left_out)}",
                      RuntimeWarning, stacklevel=2)
    spec.option.timestep = timestep
    for geom in spec.geoms:
        geom.contype = ROBOT_CONTYPE
        geom.conaffinity = 0
    spec.option.gravity = [0.0, 0.0, -9.81]
    joints = {j.name: j for j in spec.joints}
    for name, tau_max in zip(robot.joint_names, robot.limits.tau_max):
        if name not in joints:
            raise ModelError(f"{robot.urdf_path}: joint '{name}' missing in MuJoCo's model")
        joints[name].armature = 0.0
        joints[name].damping = np.zeros(3)
        joints[name].frictionloss = 0.0
        act = spec.add_actuator()
        act.name = actuator_name(name)
        act.target = name
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_motor()
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-float(tau_max), float(tau_max)]
    bodies = {b.name: b for b in spec.bodies}
    model = robot.model
    for frame in frames:
        f = model.frames[robot.frame_id(frame)]
        body_name = _child_link_of_joint(robot, model.names[f.parentJoint])
        if body_name not in bodies:
            raise ModelError(f"{robot.urdf_path}: body '{body_name}' of frame '{frame}' not in MuJoCo")
        site = bodies[body_name].add_site()
        site.name = site_name(frame)
        site.pos = f.placement.translation.copy()
        site.quat = pin.Quaternion(f.placement.rotation).coeffs()[[3, 0, 1, 2]]  # (w, x, y, z)
    return spec


def _child_link_of_joint(robot: RobotModel, joint: str) -> str:
    """The URDF link a joint moves: the body frame whose parent frame is that joint's frame."""
    model = robot.model
    jframe = model.getFrameId(joint, pin.FrameType.JOINT)
    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.parentFrame == jframe:
            return f.name
    raise ModelError(f"{robot.urdf_path}: no link attached to joint '{joint}'")


def compile_arm(robot: RobotModel, *, timestep: float = 1e-3,
                frames: Sequence[str] = ()) -> mujoco.MjModel:
    """Compiled MjModel of :func:`arm_spec`."""
    return arm_spec(robot, timestep=timestep, frames=frames).compile()


def qpos_indices(mj_model: mujoco.MjModel, joint_names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """(qpos, qvel) addresses of the named 1-DoF joints in MuJoCo, in the given order."""
    qpos, qvel = [], []
    for name in joint_names:
        jid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise ModelError(f"joint '{name}' not in the MuJoCo model")
        qpos.append(mj_model.jnt_qposadr[jid])
        qvel.append(mj_model.jnt_dofadr[jid])
    return np.array(qpos), np.array(qvel)
