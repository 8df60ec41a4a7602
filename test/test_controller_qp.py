"""The QP of eq. 10: with no inequality active its q̈ is Pinocchio's forward dynamics (ABA) of its
own τ and F_c; the structure is fixed; the problem is a value a second solver can re-solve."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controller_helpers import Q0, lwr, panda, panda_frame, static_obstacle, tight, tip_pose
from whole_body_controller.controller import WholeBodyController
from whole_body_controller.daqp_solver import DaqpSolver
from whole_body_controller.osqp_solver import OsqpSolver


def _aba_residual(robot, ctrl, res, q, qd):
    """‖q̈_QP - ABA(q, q̇, τ_QP + J_c^T F_c)‖∞, J_c from a separate Pinocchio data."""
    m = robot.model
    d = m.createData()
    tau = res.tau.copy()
    if res.forces is not None:
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        for f, F in zip(ctrl.config.contact_frames, res.forces):
            J = pin.getFrameJacobian(m, d, m.getFrameId(f), pin.LOCAL_WORLD_ALIGNED)[:3]
            tau += J.T @ F
    return np.abs(res.qdd - pin.aba(m, d, q, qd, tau)).max()


def test_qdd_is_aba_of_tau_motion_lwr():
    robot = lwr()
    rng = np.random.default_rng(3)
    far = {"obstacle_1": static_obstacle([2.0, 2.0, 2.0])}
    for k in range(5):
        ctrl = WholeBodyController(robot, tight())  # reference centre = this state's tip
        q = Q0 + rng.uniform(-0.2, 0.2, 7)
        qd = rng.uniform(-0.05, 0.05, 7)
        res = ctrl.tick(0.0, q, qd, far)
        assert res.fallback == "none" and res.status == "solved"
        assert res.active == [], res.active          # no inequality active
        assert _aba_residual(robot, ctrl, res, q, qd) <= 1e-8


def test_qdd_is_aba_of_tau_and_contact_force():
    robot = lwr()
    ctrl = WholeBodyController(robot, tight(task_mode="force", obstacle_ids=[], obstacle_radii=[]))
    q, qd = Q0.copy(), np.zeros(7)
    res = ctrl.tick(0.0, q, qd, {}, {"contact_normal": 50.0})
    assert res.fallback == "none" and res.active == [], res.active
    assert res.forces[0][2] == pytest.approx(20.0, abs=1e-3)  # F_ref = 20 N on the robot, +z
    assert _aba_residual(robot, ctrl, res, q, qd) <= 1e-8


def test_qdd_is_aba_of_tau_panda():
    robot = panda()
    frame = panda_frame(robot)
    cfg = tight(task_frame=frame, contact_frames=[], contact_normals=[], force_bound_ids=[],
                obstacle_ids=[], obstacle_radii=[])
    ctrl = WholeBodyController(robot, cfg)
    q = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])
    qd = np.full(7, 0.1)
    res = ctrl.tick(0.0, q, qd)
    assert res.fallback == "none" and res.active == [], res.active
    assert _aba_residual(robot, ctrl, res, q, qd) <= 1e-8


def test_structure_fixed_and_problem_is_a_value(tmp_path):
    """Values change tick to tick, the sparsity does not; the saved problem re-solves to the same χ
    with a fresh solver instance (no warm start, different settings)."""
    robot = lwr()
    ctrl = WholeBodyController(robot, tight())
    pattern = ctrl.structure.A_pattern.copy()
    rng = np.random.default_rng(0)
    obs = {"obstacle_1": static_obstacle([0.56, 0.12, 0.27])}
    for k in range(3):
        res = ctrl.tick(0.001 * k, Q0 + rng.uniform(-0.05, 0.05, 7), np.zeros(7), obs)
        assert res.fallback == "none"
        # every non-zero the pieces wrote lies inside the declared pattern
        assert not np.any((ctrl.problem.A != 0) & ~pattern)
    assert np.array_equal(pattern, ctrl.structure.A_pattern)
    ctrl.problem.save(tmp_path / "qp.npz")
    data = np.load(tmp_path / "qp.npz")
    assert data["A"].shape == (ctrl.structure.m, ctrl.var.n) and len(data["labels"]) == ctrl.structure.m
    x2 = OsqpSolver(ctrl.structure, eps_abs=1e-10, eps_rel=1e-10, polishing=True, rho=1.0,
                    max_iter=20000).solve(ctrl.problem).x
    assert np.allclose(x2[ctrl.var.tau], res.tau, atol=1e-6)


def test_daqp_and_osqp_give_the_same_torques_also_with_active_rows():
    """qp_solver daqp (default) and osqp on the same states: a 400-tick ABA closed loop with the
    tool driven into a sphere (the obstacle row binds) and the posture near a joint limit; the
    τ agree to OSQP's tolerance, the active sets are the same."""
    robot = lwr()
    m = robot.model
    d = m.createData()
    tip = tip_pose(robot, Q0).translation
    centre = tip + np.array([0.0, 0.02 + 0.05 + 0.03, 0.02])
    base = dict(sinusoid_centre=list(centre), sinusoid_amplitude=0.0, min_jerk_weight=1e-3,
                max_position_error=0.0)
    ctrls = {s: WholeBodyController(robot, tight(qp_solver=s, **base)) for s in ("daqp", "osqp")}
    assert isinstance(ctrls["daqp"].solver, DaqpSolver)
    obstacles = {"obstacle_1": static_obstacle(centre, 0.05)}
    q, qd = Q0.copy(), np.zeros(7)
    worst, bound = 0.0, 0
    for k in range(400):
        res = {s: c.tick(k * 1e-3, q, qd, obstacles) for s, c in ctrls.items()}
        assert all(r.fallback == "none" for r in res.values()), {s: r.reason for s, r in res.items()}
        worst = max(worst, float(np.abs(res["daqp"].tau - res["osqp"].tau).max()))
        act = [a for a in res["daqp"].active if a.startswith("obstacle_avoidance")]
        assert ctrls["daqp"].last_active_set() == res["daqp"].active   # the on-demand form
        bound += bool(act)
        if act:
            assert act == [a for a in res["osqp"].active if a.startswith("obstacle_avoidance")]
        qd = qd + 1e-3 * pin.aba(m, d, q, qd, res["daqp"].tau)
        q = q + 1e-3 * qd
    assert bound > 50, bound              # the obstacle row did bind for a while
    assert worst < 1e-6, worst


def _touching_spheres(robot, n, seed=0):
    """n spheres of 5 cm, 0.15 m around the tool in seeded directions: some inside the arm."""
    tip = tip_pose(robot, Q0).translation
    dv = np.random.default_rng(seed).normal(size=(n, 3))
    dv /= np.linalg.norm(dv, axis=1)[:, None]
    return {f"o{i}": static_obstacle(tip + 0.15 * v + [0.0, 0.0, 0.05], 0.05)
            for i, v in enumerate(dv)}


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_the_relaxed_qp_is_the_lifted_qp_with_one_weighted_slack_per_row(solver):
    """Fallback 1 (qp.py): with spheres inside the arm the hard QP is infeasible; the answer is
    the QP over [χ, s] with one slack per relaxable row of a finite bound, of weight
    w_s / (a_iᵀ P⁻¹ a_i), built and solved here by hand (dense, DAQP on the lifted problem,
    no soft rows); the equation of motion and the torque limits hold exactly. DAQP answers it
    with soft rows on the hard QP's variables, OSQP on its own lifted problem."""
    import daqp

    robot = lwr()
    obstacles = _touching_spheres(robot, 4)
    ctrl = WholeBodyController(robot, tight(qp_solver=solver, obstacle_ids=list(obstacles),
                                            obstacle_radii=[0.05] * 4))
    res = ctrl.tick(0.0, Q0, np.zeros(7), obstacles)
    assert res.fallback == "slack" and res.slack_max > 1e-3, res.status
    pb, s = ctrl.problem, ctrl.structure
    rows = np.flatnonzero(s.relaxable & (np.isfinite(pb.l) | np.isfinite(pb.u)))
    keep = np.flatnonzero(~s.relaxable | np.isfinite(pb.l) | np.isfinite(pb.u))
    n, ns = pb.q.size, rows.size
    a = pb.A[rows]
    norm2 = np.einsum("ij,ij->i", a, np.linalg.solve(pb.P, a.T).T)
    # a row acting on nothing (a P⁻¹ a < 1e-11, DAQP's zero_tol: it leaves such rows out) gets
    # w_s: its slack is fixed by its bound alone
    weights = ctrl.config.slack_weight / np.where(norm2 >= 1e-11, norm2, 1.0)
    H = np.zeros((n + ns, n + ns))
    H[:n, :n] = pb.P
    H[n:, n:] = np.diag(weights)
    A = np.zeros((len(keep), n + ns))
    A[:, :n] = pb.A[keep]
    A[np.searchsorted(keep, rows), n + np.arange(ns)] = 1.0
    lo, hi = np.maximum(pb.l[keep], -1e30), np.minimum(pb.u[keep], 1e30)
    sense = np.where(lo == hi, 5, 0).astype(np.intc)
    x, _, flag, _ = daqp.solve(H, np.concatenate([pb.q, np.zeros(ns)]), A, hi, lo, sense)
    assert flag == 1
    tau = x[ctrl.var.tau]
    assert np.abs(res.tau - tau).max() <= 1e-5 * max(1.0, np.abs(tau).max()), \
        np.abs(res.tau - tau).max()
    assert np.abs(res.slack_max - np.abs(x[n:]).max()) <= 1e-4 * np.abs(x[n:]).max()
    chi = np.concatenate([res.qdd, res.tau, res.forces.ravel()])
    eom = ctrl.eom.block.rows
    assert np.abs(pb.A[eom] @ chi - pb.u[eom]).max() < 1e-6
    assert np.all(np.abs(res.tau) <= robot.limits.tau_max + 1e-9)
