"""Shared set-up of the controller tests: the robots, the E1/E2 start state, small utilities."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from sensor_msgs.msg import JointState

from smooth_constraint_control.contract.bound_msgs import time_to_msg
from smooth_constraint_control.contract.bounds import SmoothedForceLimits, SmoothedObstacles
from smooth_constraint_control.models.robot_model import load_robot_model
from whole_body_controller.bound_inputs import ObstacleState
from whole_body_controller.config import ControllerConfig
from whole_body_controller.controller import WholeBodyController
from whole_body_controller.osqp_solver import OsqpSolver

Q0 = np.array([0.0, -0.6, 0.0, 1.5, 0.0, -1.0416, 0.0])  # agreed E1/E2 start
DT = 1e-3


def lwr():
    return load_robot_model(required_frames=["tool_tip"])


def panda():
    """example-robot-data's Panda, fingers locked; task/contact frame 'panda_hand_tcp' or hand."""
    import example_robot_data as erd
    p = erd.load("panda")
    fingers = {n: 0.0 for n in p.model.names if "finger" in n}
    from pathlib import Path
    share = Path(p.urdf).resolve().parents[4]  # <share>/example-robot-data/robots/<robot>/urdf/x.urdf
    return load_robot_model(p.urdf, locked_joints=fingers, required_frames=["panda_hand"],
                            package_dirs=[str(share)])


def panda_frame(robot) -> str:
    for name in ("panda_hand_tcp", "panda_hand", "panda_link8"):
        if robot.model.existFrame(name):
            return name
    raise AssertionError("no Panda end-effector frame")


def tip_pose(robot, q, frame="tool_tip"):
    d = robot.model.createData()
    pin.framesForwardKinematics(robot.model, d, q)
    return d.oMf[robot.model.getFrameId(frame)].copy()


def static_obstacle(centre, radius=None) -> ObstacleState:
    return ObstacleState(np.asarray(centre, float), np.zeros(3), np.zeros(3),
                         0.05 if radius is None else radius, 0.0)


def smoothed_obstacle_msg(stamp, ids, centres, velocities=None) -> SmoothedObstacles:
    n = len(ids)
    c = np.asarray(centres, float).reshape(1, n, 3)
    v = np.zeros_like(c) if velocities is None else np.asarray(velocities, float).reshape(1, n, 3)
    return SmoothedObstacles(stamp, ids, [0.0], c, v, np.zeros_like(c))


def force_limits(stamp, ids, values, rates=None) -> SmoothedForceLimits:
    values = np.atleast_1d(np.asarray(values, float)).reshape(1, -1)
    rates = np.zeros_like(values) if rates is None else np.asarray(rates, float).reshape(1, -1)
    return SmoothedForceLimits(stamp, ids, [0.0], values, rates)


def solve_without(ctrl: WholeBodyController, constraint):
    """The same QP as the last tick with ``constraint``'s rows removed (made free); returns χ."""
    pb = ctrl.problem
    saved = pb.l.copy(), pb.u.copy()
    rows = constraint.block.rows
    pb.l[rows], pb.u[rows] = -np.inf, np.inf
    try:
        res = OsqpSolver(ctrl.structure, eps_abs=1e-9, eps_rel=1e-9, polishing=True,
                         max_iter=20000).solve(pb)
    finally:
        pb.l[:], pb.u[:] = saved
    assert res.ok, res.status
    return res.x


def row_violation(ctrl: WholeBodyController, constraint, x) -> np.ndarray:
    """max(l - Ax, Ax - u, 0) of ``constraint``'s rows at χ = x (with the tick's l, u)."""
    pb = ctrl.problem
    r = constraint.block.rows
    ax = pb.A[r] @ x
    return np.maximum(np.maximum(pb.l[r] - ax, ax - pb.u[r]), 0.0)


#: the E2 sphere (in a running system the scenario's): the default obstacle of these tests
OBSTACLE_1 = dict(obstacle_ids=["obstacle_1"], obstacle_radii=[0.05])


def tight(**kw) -> ControllerConfig:
    """A config with tight solver tolerances (tests comparing with Pinocchio to 1e-8), with
    ``OBSTACLE_1`` unless obstacles are given."""
    for k, v in OBSTACLE_1.items():
        kw.setdefault(k, v)
    kw.setdefault("eps_abs", 1e-10)
    kw.setdefault("eps_rel", 1e-10)
    kw.setdefault("max_iter", 20000)
    return ControllerConfig(**kw)


def joint_state(t: float, names, q, qd):
    """A sensor_msgs/JointState stamped t (sim time) with these names, positions, velocities."""
    msg = JointState()
    msg.header.stamp = time_to_msg(t)
    msg.name = list(names)
    msg.position = [float(x) for x in q]
    msg.velocity = [float(x) for x in qd]
    return msg
