"""Closed loops with Pinocchio forward dynamics (semi-implicit Euler, dt = 1 ms): joint limits at
an unreachable target, a static sphere on the E2 path, the contact force under a dropping bound.

The integration is independent of the controller's QP: q̈ comes from Pinocchio's ABA (free motion)
or its KKT constrained dynamics ``forwardDynamics`` with the rigid normal contact (force phase),
given only the commanded τ.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

from controller_helpers import DT, OBSTACLE_1, Q0, lwr, static_obstacle, tip_pose
from whole_body_controller.config import ControllerConfig
from whole_body_controller.controller import WholeBodyController


@pytest.fixture(scope="module")
def robot():
    return lwr()


def test_joint_limits_hold_at_an_unreachable_target(robot):
    """5 s driven at a Cartesian target out of reach and a posture beyond every joint limit."""
    lim = robot.limits
    cfg = ControllerConfig(sinusoid_centre=[1.2, 0.8, 1.0], sinusoid_amplitude=0.0,
                           posture_weight=0.5, posture_kp=200.0, posture_kd=2.0,
                           obstacle_ids=[], obstacle_radii=[])
    ctrl = WholeBodyController(robot, cfg)
    sign = np.array([1, -1, 1, -1, 1, -1, 1], float)
    ctrl.posture_task.q_ref = np.where(sign > 0, lim.q_max + 1.0, lim.q_min - 1.0)
    m = robot.model
    d = m.createData()
    q, qd = Q0.copy(), np.zeros(7)
    worst_q, worst_qd, near_q, near_qd = -np.inf, -np.inf, 0, 0
    for k in range(5000):
        res = ctrl.tick(k * DT, q, qd)
        assert np.all(np.isfinite(res.tau)) and np.all(np.abs(res.tau) <= lim.tau_max)
        qdd = pin.aba(m, d, q, qd, res.tau)
        qd = qd + DT * qdd
        q = q + DT * qd
        worst_q = max(worst_q, np.max(np.maximum(q - lim.q_max, lim.q_min - q)))
        worst_qd = max(worst_qd, np.max(np.abs(qd) - lim.qd_max))
        near_q += int(np.any(np.minimum(lim.q_max - q, q - lim.q_min) < cfg.joint_limit_margin + 0.01))
        near_qd += int(np.any(np.abs(qd) > 0.95 * lim.qd_max))
    assert worst_q <= 0.0, f"position limit exceeded by {worst_q} rad"
    assert worst_qd <= 1e-6, f"velocity limit exceeded by {worst_qd} rad/s"
    # the limits were actually reached (the test can fail)
    assert near_q > 1000 and near_qd > 10, (near_q, near_qd)


def _true_distance(robot, q, centre, radius):
    """Min signed distance robot - sphere, with a separate Pinocchio geometry model (coal)."""
    gm = robot.collision_model.copy()
    sphere = pin.GeometryObject("sphere", 0, 0, pin.SE3(np.eye(3), np.asarray(centre)), coal.Sphere(radius))
    sphere.parentFrame = 0
    s = gm.addGeometryObject(sphere)
    for i in range(s):
        if gm.geometryObjects[i].parentJoint > 0:
            gm.addCollisionPair(pin.CollisionPair(i, s))
    gd = pin.GeometryData(gm)
    m = robot.model
    d = m.createData()

    def dist(q):
        pin.updateGeometryPlacements(m, d, gm, gd, q)
        pin.computeDistances(gm, gd)
        return min(r.min_distance for r in gd.distanceResults)
    return dist


def test_static_sphere_on_the_path_keeps_distance(robot):
    """E2 sinusoid (A = 0.15 m along y) with a sphere r = 5 cm 12 cm along the path: d ≥ 0."""
    c = tip_pose(robot, Q0).translation
    centre = c + np.array([0.0, 0.12, 0.0])
    ctrl = WholeBodyController(robot, ControllerConfig(**OBSTACLE_1))
    obs = {"obstacle_1": static_obstacle(centre, 0.05)}
    dist = _true_distance(robot, Q0, centre, 0.05)
    m = robot.model
    d = m.createData()
    q, qd = Q0.copy(), np.zeros(7)
    dmin = np.inf
    for k in range(2000):
        res = ctrl.tick(k * DT, q, qd, obs)
        assert res.fallback == "none", res.reason
        qd = qd + DT * pin.aba(m, d, q, qd, res.tau)
        q = q + DT * qd
        if k % 5 == 0:
            dmin = min(dmin, dist(q))
    assert dmin >= 0.0, f"penetration {dmin} m"

    assert dmin < 0.02, dmin  # the path goes through the sphere: the constraint was active


def test_contact_force_below_the_dropping_bound(robot):
    """Force mode, raw bound 50 -> 12 -> 0 N: the contact force of the constrained dynamics
    (Pinocchio forwardDynamics with the rigid normal contact) stays in [0, f̄] at every tick."""
    ctrl = WholeBodyController(robot, ControllerConfig(task_mode="force", obstacle_ids=[],
                                                       obstacle_radii=[]))
    m = robot.model
    d = m.createData()
    fid = m.getFrameId("tool_tip")
    n = np.array([0.0, 0.0, 1.0])
    q, qd = Q0.copy(), np.zeros(7)
    forces = []
    for k in range(900):
        t = k * DT
        fbar = 50.0 if t < 0.3 else (12.0 if t < 0.6 else 0.0)
        res = ctrl.tick(t, q, qd, {}, {"contact_normal": fbar})
        assert res.fallback == "none", res.reason
        pin.forwardKinematics(m, d, q, qd, np.zeros(7))
        pin.computeJointJacobians(m, d, q)
        Jn = (n @ pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[:3])[None, :]
        gamma = np.array([n @ pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED).linear])
        qdd = pin.forwardDynamics(m, d, q, qd, res.tau, Jn, gamma)
        lam = float(d.lambda_c[0])
        forces.append(lam)
        assert -1e-4 <= lam <= fbar + 1e-4, (t, lam, fbar)
        qd = qd + DT * qdd
        q = q + DT * qd
    forces = np.array(forces)
    assert forces[250] == pytest.approx(20.0, abs=0.05)   # F_ref while the bound allows it
    assert forces[550] == pytest.approx(12.0, abs=0.05)   # held at the bound
