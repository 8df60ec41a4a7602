"""Each constraint binds in a state built for it: the solution satisfies it to solver tolerance,
and the same QP without that constraint violates it (so each test can fail)."""

from __future__ import annotations

import numpy as np
import pytest

from controller_helpers import (Q0, lwr, panda, panda_frame, row_violation, solve_without,
                                static_obstacle, tight, tip_pose)
from whole_body_controller.controller import WholeBodyController

TOL = 1e-6      # satisfied to solver tolerance (eps 1e-10 + polishing)
VIOLATED = 1e-3  # clearly violated without the constraint

NO_OBSTACLE = dict(obstacle_ids=[], obstacle_radii=[])


@pytest.fixture(scope="module")
def robot():
    return lwr()


def _posture_only(**kw):
    """Only the posture task drives the arm (frame task off), so a target beyond a limit pushes."""
    base = dict(weight_position=0.0, weight_orientation=0.0, posture_weight=1.0, posture_kp=100.0,
                posture_kd=0.0, min_jerk_weight=0.0, **NO_OBSTACLE)
    return tight(**{**base, **kw})


def _check(ctrl, constraint, res, label_part):
    assert res.fallback == "none", res.reason
    assert row_violation(ctrl, constraint, np.concatenate([res.qdd, res.tau, res.forces.ravel()])).max() <= TOL
    assert any(label_part in a for a in res.active), res.active
    x_without = solve_without(ctrl, constraint)
    assert row_violation(ctrl, constraint, x_without).max() > VIOLATED


def _limit_case(robot, frame, kind):
    lim = robot.limits
    j = 3
    q, qd = (Q0.copy() if robot.nv == 7 and frame == "tool_tip"
             else np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])), np.zeros(robot.nv)
    extra = {} if frame == "tool_tip" else dict(task_frame=frame, contact_frames=[],
                                                contact_normals=[], force_bound_ids=[])
    if kind == "position":
        cfg = _posture_only(joint_limit_margin=0.02, **extra)
        q[j] = lim.q_max[j] - 0.02 - 0.005
        qd[j] = 0.5
    elif kind == "velocity":
        cfg = _posture_only(**extra)
        q[j] = 0.5 * (lim.q_min[j] + lim.q_max[j])
        qd[j] = lim.qd_max[j] - 0.01
    else:  # torque: small δt_c so the joint limits allow the huge acceleration the posture asks
        cfg = _posture_only(joint_limit_dt=0.002, posture_kp=1e5, **extra)
        j = 1
    ctrl = WholeBodyController(robot, cfg)
    ctrl.posture_task.q_ref = q.copy()
    ctrl.posture_task.q_ref[j] = lim.q_max[j] + 0.5   # beyond the limit: unreachable
    res = ctrl.tick(0.0, q, qd)
    return ctrl, res, robot.joint_names[j]


@pytest.mark.parametrize("which", ["lwr", "panda"])
def test_joint_position_limit_binds(robot, which):
    r = robot if which == "lwr" else panda()
    frame = "tool_tip" if which == "lwr" else panda_frame(r)
    ctrl, res, joint = _limit_case(r, frame, "position")
    _check(ctrl, ctrl.position_limit, res, f"joint_position_limit[{joint}]")


def test_joint_velocity_limit_binds(robot):
    ctrl, res, joint = _limit_case(robot, "tool_tip", "velocity")
    _check(ctrl, ctrl.velocity_limit, res, f"joint_velocity_limit[{joint}]")


def test_torque_limit_binds(robot):
    ctrl, res, joint = _limit_case(robot, "tool_tip", "torque")
    _check(ctrl, ctrl.torque_limit, res, f"torque_limit[{joint}]")
    assert np.all(np.abs(res.tau) <= robot.limits.tau_max)


def test_obstacle_avoidance_binds(robot):
    """Tip moving at 0.2 m/s toward a sphere 3 cm away, the frame target at the sphere's centre."""
    tip = tip_pose(robot, Q0).translation
    probe_centre = tip + np.array([0.0, 0.0, 0.02])       # probe sphere centre (tool z down)
    centre = probe_centre + np.array([0.0, 0.02 + 0.05 + 0.03, 0.0])
    cfg = tight(sinusoid_centre=list(centre), sinusoid_amplitude=0.0, min_jerk_weight=0.0,
                max_position_error=0.0)   # the full PD pushes the tip into the sphere
    ctrl = WholeBodyController(robot, cfg)
    import pinocchio as pin
    m = robot.model
    d = m.createData()
    pin.computeJointJacobians(m, d, Q0)
    J = pin.getFrameJacobian(m, d, m.getFrameId("tool_tip"), pin.LOCAL_WORLD_ALIGNED)
    qd = np.linalg.pinv(J) @ np.array([0.0, 0.2, 0.0, 0.0, 0.0, 0.0])
    res = ctrl.tick(0.0, Q0, qd, {"obstacle_1": static_obstacle(centre, 0.05)})
    assert res.min_distance["obstacle_1"] == pytest.approx(0.03, abs=2e-3)
    _check(ctrl, ctrl.obstacle, res, "obstacle_avoidance[obstacle_1:link_7_2]")


def test_contact_force_bound_binds(robot):
    ctrl = WholeBodyController(robot, tight(task_mode="force", **NO_OBSTACLE))
    res = ctrl.tick(0.0, Q0, np.zeros(7), {}, {"contact_normal": 10.0})
    assert res.forces[0][2] == pytest.approx(10.0, abs=1e-5)
    _check(ctrl, ctrl.force_bound, res, "contact_force_bound[contact_normal]")


def test_coupled_force_bound_binds(robot):
    """f1 + f2 ≤ f3 (paper §III.A): two contacts asked for 20 N each, f̄3 = 30 N."""
    cfg = tight(task_mode="force", contact_frames=["tool_tip", "link_5"],
                contact_normals=[0.0, 0.0, 1.0, 0.0, 0.0, 1.0], force_bound_ids=["f1", "f2"],
                coupled_bound_matrix=[1.0, 1.0], coupled_bound_ids=["f3"], **NO_OBSTACLE)
    ctrl = WholeBodyController(robot, cfg)
    res = ctrl.tick(0.0, Q0, np.zeros(7), {}, {"f1": 50.0, "f2": 50.0, "f3": 30.0})
    assert res.forces[:, 2].sum() == pytest.approx(30.0, abs=1e-5)
    _check(ctrl, ctrl.coupled_bound, res, "coupled_force_bound[f3]")


def test_rigid_contact_holds(robot):
    """The posture pulls the elbow; with the contact rows the tip does not accelerate along n."""
    ctrl = WholeBodyController(robot, tight(task_mode="force", posture_weight=1.0, posture_kp=100.0,
                                            **NO_OBSTACLE))
    ctrl.posture_task.q_ref = Q0 + np.array([0, 0.3, 0, 0.3, 0, 0, 0])
    res = ctrl.tick(0.0, Q0, np.zeros(7), {}, {"contact_normal": 50.0})
    assert res.fallback == "none"
    x = np.concatenate([res.qdd, res.tau, res.forces.ravel()])
    assert row_violation(ctrl, ctrl.rigid_contact, x).max() <= TOL
    assert row_violation(ctrl, ctrl.rigid_contact, solve_without(ctrl, ctrl.rigid_contact)).max() > VIOLATED


def test_equation_of_motion_holds(robot):
    ctrl = WholeBodyController(robot, tight(**NO_OBSTACLE))
    ctrl.posture_task.q_ref = Q0 + 0.2
    res = ctrl.tick(0.0, Q0, np.zeros(7))
    x = np.concatenate([res.qdd, res.tau, res.forces.ravel()])
    assert row_violation(ctrl, ctrl.eom, x).max() <= TOL
    assert row_violation(ctrl, ctrl.eom, solve_without(ctrl, ctrl.eom)).max() > VIOLATED
