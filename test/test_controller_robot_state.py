"""RobotState (the per-tick Pinocchio quantities) against independent computations: M and h
against RNEA, the distance Jacobian against finite differences of coal distances, the bias term
n^T J̇_p q̇ against Pinocchio's classical acceleration of an operational frame put at the witness point."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from controller_helpers import OBSTACLE_1, Q0, lwr, tip_pose
from whole_body_controller.robot_state import RobotState


def test_mass_matrix_and_bias_against_rnea():
    robot = lwr()
    st = RobotState(robot, ["tool_tip"])
    rng = np.random.default_rng(1)
    q, qd = robot.random_configuration(rng, 0.1), rng.uniform(-1, 1, 7)
    st.update(q, qd)
    m = robot.model
    d = m.createData()
    qdd = rng.uniform(-1, 1, 7)
    assert np.allclose(st.M @ qdd + st.h, pin.rnea(m, d, q, qd, qdd), atol=1e-10)
    assert np.allclose(st.M, st.M.T)


def test_distance_jacobian_and_bias_independent():
    robot = lwr()
    m = robot.model
    centre = tip_pose(robot, Q0).translation + np.array([0.03, 0.12, 0.05])
    st = RobotState(robot, ["tool_tip"], ["o"], activation_distance=1.0)
    rng = np.random.default_rng(2)
    q = Q0 + rng.uniform(-0.1, 0.1, 7)
    qd = rng.uniform(-0.5, 0.5, 7)
    st.update(q, qd, {"o": centre}, {"o": 0.05})
    od = st.obstacles["o"]
    assert od.active.sum() >= 10
    # finite differences of the coal distances along q̇ (central, h = 1e-6)
    h = 1e-6
    plus, minus = RobotState(robot, ["tool_tip"], ["o"], 1.0), RobotState(robot, ["tool_tip"], ["o"], 1.0)
    plus.update(q + h * qd, qd, {"o": centre})
    minus.update(q - h * qd, qd, {"o": centre})
    act = od.active
    fd = (plus.obstacles["o"].distance[act] - minus.obstacles["o"].distance[act]) / (2 * h)
    assert np.allclose(od.velocity[act], fd, atol=1e-5)
    assert np.allclose(od.jacobian[act] @ qd, fd, atol=1e-5)
    # bias: classical acceleration (q̈ = 0) of a frame fixed on the body at the witness point
    gm = st.geom_model
    pairs = [int(k) for k in np.flatnonzero(act)]
    for k in pairs[:5]:
        geom = gm.geometryObjects[gm.collisionPairs[k].first]
        j = geom.parentJoint
        dm = m.createData()
        pin.forwardKinematics(m, dm, q)
        local = dm.oMi[j].actInv(od.witness[k])
        model2 = m.copy()
        fid = model2.addFrame(pin.Frame("witness", j, 0, pin.SE3(np.eye(3), local), pin.FrameType.OP_FRAME))
        d2 = model2.createData()
        pin.forwardKinematics(model2, d2, q, qd, np.zeros(7))
        pin.updateFramePlacements(model2, d2)
        a = pin.getFrameClassicalAcceleration(model2, d2, fid, pin.LOCAL_WORLD_ALIGNED).linear
        assert abs(od.normal[k] @ a - od.bias[k]) < 1e-9, geom.name
        assert np.allclose(d2.oMf[fid].translation, od.witness[k], atol=1e-12)


def test_smoothed_sphere_containing_the_real_one_is_more_conservative():
    """3-D formulation: a smoothed sphere (c̄, r̄) with r̄ ≥ r + ‖c̄ - c‖ contains the real (c, r), so
    the signed distance the obstacle rows use, min over pairs of (‖p - c̄‖ - r̄), is never larger
    than the true robot-sphere distance (computed with a coal sphere of radius r)."""
    import coal
    from whole_body_controller.bound_inputs import ObstacleState
    from whole_body_controller.config import ControllerConfig
    from whole_body_controller.controller import WholeBodyController
    robot = lwr()
    m = robot.model
    rng = np.random.default_rng(5)
    tip = tip_pose(robot, Q0).translation
    gm = robot.collision_model.copy()
    sph = pin.GeometryObject("real", 0, 0, pin.SE3.Identity(), coal.Sphere(0.05))
    sph.parentFrame = 0
    s = gm.addGeometryObject(sph)
    for i in range(s):
        if gm.geometryObjects[i].parentJoint > 0:
            gm.addCollisionPair(pin.CollisionPair(i, s))
    gd = pin.GeometryData(gm)
    d = m.createData()
    ctrl = WholeBodyController(robot, ControllerConfig(**OBSTACLE_1, obstacle_activation_distance=2.0))
    for _ in range(20):
        c = tip + rng.uniform(-0.15, 0.15, 3) + np.array([0.0, 0.1, 0.0])
        c_bar = c + rng.uniform(-0.02, 0.02, 3)
        r_bar = 0.05 + np.linalg.norm(c_bar - c) + rng.uniform(0, 0.01)
        q = Q0 + rng.uniform(-0.05, 0.05, 7)
        res = ctrl.tick(0.0, q, np.zeros(7), {"obstacle_1": ObstacleState(c_bar, np.zeros(3),
                                                                       np.zeros(3), r_bar, 0.0)})
        gd.oMg[s] = pin.SE3(np.eye(3), c)
        pin.updateGeometryPlacements(m, d, gm, gd, q)
        gd.oMg[s] = pin.SE3(np.eye(3), c)
        pin.computeDistances(gm, gd)
        true = min(r.min_distance for r in gd.distanceResults)
        assert res.min_distance["obstacle_1"] <= true + 1e-9


def test_distance_jacobian_panda_meshes():
    """The broadphase + mesh (coal BVH) path on the Panda: n^T J_p q̇ equals finite differences."""
    from controller_helpers import panda, panda_frame
    robot = panda()
    frame = panda_frame(robot)
    q = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])
    centre = tip_pose(robot, q, frame).translation + np.array([0.0, 0.15, 0.0])
    rng = np.random.default_rng(4)
    qd = rng.uniform(-0.5, 0.5, 7)
    st = RobotState(robot, [frame], ["o"], activation_distance=0.2)
    st.update(q, qd, {"o": centre}, {"o": 0.05})
    od = st.obstacles["o"]
    act = od.active & np.isfinite(od.distance)
    assert 0 < act.sum() < len(act)          # the broadphase kept some pairs and dropped others
    h = 1e-6
    plus, minus = RobotState(robot, [frame], ["o"], 0.2), RobotState(robot, [frame], ["o"], 0.2)
    plus.update(q + h * qd, qd, {"o": centre}, {"o": 0.05})
    minus.update(q - h * qd, qd, {"o": centre}, {"o": 0.05})
    fd = (plus.obstacles["o"].distance[act] - minus.obstacles["o"].distance[act]) / (2 * h)
    assert np.allclose(od.velocity[act], fd, atol=1e-4)
