"""The MuJoCo world of sim_bridge (no ROS): dynamics agree with Pinocchio, gravity compensation
holds, a 20 N push on the E1 box is read back, runs are bit-identical, bad commands are rejected."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from sim_bridge.world import SimulationError, SimWorld, WorldSettings
from smooth_constraint_control.contract.scenario_file import load_scenario


@pytest.fixture(scope="module")
def e1(lwr):
    return load_scenario("e1_force.yaml", lwr)


@pytest.fixture(scope="module")
def e2(lwr):
    return load_scenario("e2_obstacle.yaml", lwr)


def _mass(model, data, q):
    M = pin.crba(model, data, q)
    return np.triu(M) + np.triu(M, 1).T


@pytest.mark.parametrize("damping", [0.0, 0.5])
def test_zero_torque_motion_matches_pinocchio(lwr, e2, damping):
    """200 steps with τ = 0: MuJoCo (implicitfast) vs Pinocchio (CRBA + RNEA) integrated with the
    same scheme, semi-implicit Euler with implicit joint damping D:
    (M + dt D) q̈ = −h(q, q̇) − D q̇, q̇⁺ = q̇ + dt q̈, q⁺ = q + dt q̇⁺. Agree to 1e-6."""
    w = SimWorld(e2, lwr, WorldSettings(joint_damping=damping))
    m, d, dt = lwr.model, lwr.model.createData(), e2.dt
    q, v = e2.q0.copy(), e2.qd0.copy()
    err = 0.0
    for _ in range(200):
        w.step(np.zeros(lwr.nv))
        h = pin.rnea(m, d, q, v, np.zeros(lwr.nv))
        a = np.linalg.solve(_mass(m, d, q) + dt * damping * np.eye(lwr.nv), -h - damping * v)
        v = v + dt * a
        q = q + dt * v
        err = max(err, np.abs(w.q - q).max(), np.abs(w.qd - v).max())
    assert np.abs(w.q - e2.q0).max() > 0.1  # the arm really fell: the comparison is not trivial
    assert err < 1e-6
    assert w.contact_wrench().contacts == 0 and w.hold_steps == 0


def test_gravity_compensation_holds_the_arm(lwr, e2):
    """τ = g(q) from Pinocchio every step: drift ≤ 1e-4 rad over 2 s."""
    w = SimWorld(e2, lwr)
    drift = 0.0
    for _ in range(2000):
        w.step(w.gravity())
        drift = max(drift, np.abs(w.q - e2.q0).max())
    assert drift <= 1e-4
    assert w.hold_steps == 0


def _push_controller(lwr, x0, R0, force):
    """τ = g(q) + J^T [f; m] − 20 M(q) q̇: push −force·z on the box, PD on x, y and orientation."""
    m, d, fid = lwr.model, lwr.model.createData(), lwr.frame_id("tool_tip")

    def tau(w):
        q, qd = w.q, w.qd
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
        oMf = d.oMf[fid]
        v = J @ qd
        e = x0 - oMf.translation
        f = np.array([400 * e[0] - 40 * v[0], 400 * e[1] - 40 * v[1], -force])
        rot = 2.0 * pin.log3(R0 @ oMf.rotation.T) - 0.05 * v[3:]
        return w.gravity(q) + J.T @ np.r_[f, rot] - 20.0 * (_mass(m, d, q) @ qd), J

    return tau


def test_20N_push_is_read_back(lwr, e1):
    """A simple force controller pushes 20 N on the box; the measured wrench (force on the robot,
    world frame) reads +20 N along the normal within 2 %, and equals the force inferred from the
    applied joint torques by statics with Pinocchio's Jacobian (τ − g(q) = −J^T F)."""
    w = SimWorld(e1, lwr)
    d = lwr.model.createData()
    pin.framesForwardKinematics(lwr.model, d, e1.q0)
    oMf = d.oMf[lwr.frame_id("tool_tip")]
    assert e1.box.top_center[2] == pytest.approx(oMf.translation[2], abs=1e-12)  # just touching
    ctrl = _push_controller(lwr, oMf.translation.copy(), oMf.rotation.copy(), 20.0)
    forces = []
    for _ in range(1500):
        tau, J = ctrl(w)
        w.step(tau)
        forces.append(w.contact_wrench().force)
    forces = np.array(forces[-500:])
    normal = e1.box.normal
    fn = forces @ normal
    assert np.all(np.abs(fn - 20.0) <= 0.02 * 20.0)
    assert np.abs(forces - np.outer(fn, normal)).max() < 0.4  # tangential: held, small
    cw = w.contact_wrench()
    assert cw.contacts >= 1 and cw.other_contacts == 0
    # Statics: the last step applied τ at (nearly) rest, so F = −pinv(J^T)(τ − g(q)).
    q_prev = w.q - w.qd * e1.dt
    F = -np.linalg.lstsq(J.T, w.applied_effort - w.gravity(q_prev), rcond=None)[0]
    assert cw.force == pytest.approx(F[:3], abs=0.02 * 20.0)
    assert np.abs(w.qd).max() < 1e-3


def _wrench_by_contacts(w: SimWorld):
    """The box -> tool wrench summed contact by contact (independent of the world's contact
    sensors): mj_contactForce of each contact between the box and a geom of the tool's body,
    rotated to the world frame, signed as the force on the robot, torque about tool_tip."""
    m, d = w.model, w.data
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tool_tip_site")
    box = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "contact_box")
    tool = set(np.flatnonzero(m.geom_bodyid == m.site_bodyid[site]).tolist())
    force, torque, f6, n_tool, n_other = np.zeros(3), np.zeros(3), np.zeros(6), 0, 0
    for i in range(d.ncon):
        g1, g2 = (int(g) for g in d.contact.geom[i])
        if box not in (g1, g2):
            continue
        other = g2 if g1 == box else g1
        if other not in tool:
            n_other += 1
            continue
        n_tool += 1
        mujoco.mj_contactForce(m, d, i, f6)
        frame = d.contact.frame[i].reshape(3, 3)
        sign = 1.0 if g2 == other else -1.0          # f6: the force geom1 exerts on geom2
        f = sign * frame.T @ f6[:3]
        force += f
        torque += np.cross(d.contact.pos[i] - d.site_xpos[site], f) + sign * frame.T @ f6[3:]
    return force, torque, n_tool, n_other


def test_contact_wrench_is_the_sum_over_the_tool_contacts(lwr, e1):
    """The world's wrench (MuJoCo contact sensors, netforce) equals the contact-by-contact sum:
    along a push with perturbed torques (one contact), and with the box raised into the tool so
    that its probe and link_7's cylinders penetrate it (up to 9 contacts, forces up to 1e4 N)."""
    w = SimWorld(e1, lwr)
    d = lwr.model.createData()
    pin.framesForwardKinematics(lwr.model, d, e1.q0)
    oMf = d.oMf[lwr.frame_id("tool_tip")]
    ctrl = _push_controller(lwr, oMf.translation.copy(), oMf.rotation.copy(), 30.0)
    rng = np.random.default_rng(3)
    counts = set()

    def check():
        force, torque, n_tool, n_other = _wrench_by_contacts(w)
        cw = w.contact_wrench()
        assert (cw.contacts, cw.other_contacts) == (n_tool, n_other)
        assert np.abs(cw.force - force).max() <= 1e-12 * max(1.0, np.abs(force).max())
        assert np.abs(cw.torque - torque).max() <= 1e-9       # sums of up to 1e4 N x 0.1 m
        counts.add(n_tool)

    for k in range(600):
        tau, _ = ctrl(w)
        w.step(tau + (rng.normal(0.0, 2.0, lwr.nv) if k > 300 else 0.0))
        check()
    box = mujoco.mj_name2id(w.model, mujoco.mjtObj.mjOBJ_GEOM, "contact_box")
    for dz in (0.01, 0.06, 0.1, 0.15, 0.2):
        w.model.geom_pos[box, 2] += dz
        w.reset()
        w.step(w.gravity())
        check()
        w.model.geom_pos[box, 2] -= dz
    assert {0, 1} <= counts and max(counts) >= 5, counts


def test_lockstep_runs_are_bit_identical(lwr, e1):
    """The same command sequence (contact, an invalid command, a hold step) gives bit-identical
    states in two runs."""
    rng = np.random.default_rng(7)
    base = SimWorld(e1, lwr).gravity(e1.q0)
    seq = [base + rng.normal(0.0, 0.5, lwr.nv) for _ in range(400)]
    seq[100] = np.full(lwr.nv, np.nan)
    seq[200] = None
    runs = []
    for _ in range(2):
        w = SimWorld(e1, lwr)
        states = []
        for tau in seq:
            w.step(tau)
            states.append(np.r_[w.state_snapshot(), w.contact_wrench().force])
        runs.append(np.array(states))
    assert np.array_equal(runs[0], runs[1])
    assert np.any(runs[0][:, -3:] != 0.0)  # the box was touched: contacts are part of the check


def test_bad_commands_are_rejected_and_held(lwr, e2):
    """Wrong length or NaN/inf: rejected, counted, and the step runs on the safe hold."""
    w = SimWorld(e2, lwr)
    for bad in (np.zeros(lwr.nv - 1), np.r_[np.zeros(lwr.nv - 1), np.inf],
                np.r_[np.nan, np.zeros(lwr.nv - 1)], "not a command"):
        hold = w.hold_torque()
        assert w.step(bad) is False
        assert np.allclose(w.applied_effort, hold, atol=1e-12)
    assert w.rejected == 4 and w.hold_steps == 4
    assert np.all(np.isfinite(w.q)) and np.all(np.isfinite(w.qd))


def test_torques_are_clamped_at_the_urdf_limits(lwr, e2):
    w = SimWorld(e2, lwr)
    w.step(10.0 * lwr.limits.tau_max)
    assert w.applied_effort == pytest.approx(lwr.limits.tau_max)


def test_obstacles_follow_the_schedule_without_contact(lwr, e2):
    """The mocap sphere is where the schedule says at every step and never makes a contact."""
    w = SimWorld(e2, lwr)
    c = w.player.obstacle_positions(0)[0]
    jump = int(round(3.8 / e2.dt))
    for k in range(jump + 3):
        assert np.array_equal(w.obstacle_positions(), w.player.obstacle_positions(k))
        w.step(w.gravity())
        assert w.data.ncon == 0
    assert w.obstacle_positions()[0] == pytest.approx(c + np.array([0.0, -0.35, 0.0]), abs=1e-12)


def test_world_settings_validated():
    with pytest.raises(ValueError, match="joint_damping"):
        WorldSettings(joint_damping=-1.0)
    with pytest.raises(ValueError, match="hold_damping"):
        WorldSettings(hold_damping=float("nan"))


def test_divergence_is_an_error_not_a_silent_reset(lwr, e2):
    w = SimWorld(e2, lwr)
    w.data.qvel[:] = 1e11  # beyond MuJoCo's mjMAXVAL: it would reset the state and go on
    with pytest.raises(SimulationError, match="diverged at t = 0.000 s"):
        w.step(np.zeros(lwr.nv))
