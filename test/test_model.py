"""The one robot model: Pinocchio and MuJoCo, both from the package URDF, agree; the URDF carries
the reference sheet's mass and limits; a second robot (Panda) loads through the same code."""

from __future__ import annotations

import math
import re

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from conftest import SHARED
from smooth_constraint_control.models.mujoco_model import compile_arm, qpos_indices, site_name
from smooth_constraint_control.models.robot_model import load_robot_model

# Transcribed from shared/reference/kuka_lwr4plus.md, section 3 (deg, deg/s, N m) and section 2
# (total 13.63 kg). test_transcription_matches_sheet checks these against the sheet when present.
SHEET_POS_DEG = [170, 120, 170, 120, 170, 120, 170]
SHEET_VEL_DEG = [110, 110, 128, 128, 204, 184, 184]
SHEET_TORQUE = [176, 176, 100, 100, 100, 38, 38]
SHEET_TOTAL_MASS = 13.63


def _rel(a, b):
    return np.abs(a - b).max() / max(np.abs(b).max(), 1e-12)


def test_pinocchio_and_mujoco_agree(lwr):
    """M(q), bias h(q, qd) = C(q, qd) qd + g(q), tool pose: 50 random states, 1e-6 relative."""
    mj = compile_arm(lwr, frames=["tool_tip"])
    data = mujoco.MjData(mj)
    qa, va = qpos_indices(mj, lwr.joint_names)
    site = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_SITE, site_name("tool_tip"))
    frame = lwr.frame_id("tool_tip")
    pdata = lwr.model.createData()
    rng = np.random.default_rng(20151215)
    M = np.zeros((mj.nv, mj.nv))
    for _ in range(60):
        q = lwr.random_configuration(rng)
        v = rng.uniform(-1.0, 1.0, lwr.nv) * lwr.limits.qd_max
        data.qpos[qa], data.qvel[va] = q, v
        mujoco.mj_forward(mj, data)
        mujoco.mj_fullM(mj, data, M)
        Mp = pin.crba(lwr.model, pdata, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        hp = pin.rnea(lwr.model, pdata, q, v, np.zeros(lwr.nv))
        pin.framesForwardKinematics(lwr.model, pdata, q)
        oMf = pdata.oMf[frame]
        assert _rel(M[np.ix_(va, va)], Mp) < 1e-6
        assert _rel(data.qfrc_bias[va], hp) < 1e-6
        assert _rel(data.site_xpos[site], oMf.translation) < 1e-6
        assert np.abs(data.site_xmat[site].reshape(3, 3) - oMf.rotation).max() < 1e-6


def test_flange_height_at_zero(lwr):
    """Reference sheet section 1: flange 1.1785 m above the base at q = 0; tool tip 0.1 m above it."""
    data = lwr.model.createData()
    pin.framesForwardKinematics(lwr.model, data, np.zeros(lwr.nv))
    assert data.oMf[lwr.frame_id("link_7")].translation == pytest.approx([0, 0, 1.1785], abs=1e-9)
    assert data.oMf[lwr.frame_id("tool_tip")].translation == pytest.approx([0, 0, 1.2785], abs=1e-9)


def test_mass_and_limits_equal_the_sheet(lwr):
    lim = lwr.limits
    assert lwr.total_mass == pytest.approx(SHEET_TOTAL_MASS, abs=0.005)
    assert lim.q_max == pytest.approx(np.radians(SHEET_POS_DEG), abs=1e-4)
    assert lim.q_min == pytest.approx(-np.radians(SHEET_POS_DEG), abs=1e-4)
    assert lim.qd_max == pytest.approx(np.radians(SHEET_VEL_DEG), abs=1e-4)
    assert lim.tau_max == pytest.approx(SHEET_TORQUE, abs=1e-9)
    assert lwr.joint_names == [f"joint_{i}" for i in range(1, 8)]


def test_mujoco_actuators_are_pure_torque_and_clamped(lwr):
    mj = compile_arm(lwr)
    assert mj.nu == lwr.nv and mj.opt.timestep == pytest.approx(1e-3)
    assert np.allclose(mj.actuator_ctrlrange[:, 1], lwr.limits.tau_max)
    assert np.allclose(mj.actuator_gainprm[:, 0], 1.0) and np.allclose(mj.actuator_biasprm, 0.0)
    assert np.allclose(mj.dof_damping, 0) and np.allclose(mj.dof_armature, 0)
    data = mujoco.MjData(mj)
    data.ctrl[:] = 10 * lwr.limits.tau_max
    mujoco.mj_forward(mj, data)
    assert np.allclose(data.actuator_force, lwr.limits.tau_max)


def test_arm_never_collides_with_itself(lwr):
    """Gravity compensation from Pinocchio holds a folded arm still in MuJoCo (no self-contact)."""
    mj = compile_arm(lwr)
    data = mujoco.MjData(mj)
    qa, _ = qpos_indices(mj, lwr.joint_names)
    q0 = np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0])
    data.qpos[qa] = q0
    pdata = lwr.model.createData()
    for _ in range(500):
        data.ctrl[:] = pin.computeGeneralizedGravity(lwr.model, pdata, data.qpos[qa].copy())
        mujoco.mj_step(mj, data)
        assert data.ncon == 0
    assert np.abs(data.qpos[qa] - q0).max() < 1e-4


def test_transcription_matches_sheet():
    sheet = SHARED / "reference" / "kuka_lwr4plus.md"
    if not sheet.exists():
        pytest.skip(f"{sheet} not present (shared/ is beside the repo in CI and on dev machines)")
    text = sheet.read_text()
    rows = re.findall(r"^\| (\d) \| [AE]\d \| ±(\d+) \| ±[\d.]+ \| (\d+) \| [\d.]+ \| (\d+) \|$", text, re.M)
    assert [int(r[0]) for r in rows] == list(range(1, 8))
    assert [int(r[1]) for r in rows] == SHEET_POS_DEG
    assert [int(r[2]) for r in rows] == SHEET_VEL_DEG
    assert [int(r[3]) for r in rows] == SHEET_TORQUE
    assert re.search(r"Total ([\d.]+) kg", text).group(1) == str(SHEET_TOTAL_MASS)


def test_collision_geometry_is_primitives(lwr):
    geom = lwr.collision_model
    assert geom.ngeoms == 20
    kinds = {type(g.geometry).__name__ for g in geom.geometryObjects}
    assert kinds <= {"Sphere", "Cylinder"}


def test_panda_loads_through_the_same_code():
    """Not LWR-specific: example-robot-data's Panda, fingers locked, 7 actuated joints."""
    erd = pytest.importorskip("example_robot_data")
    panda = erd.load("panda")
    fingers = {n: 0.0 for n in panda.model.names if "finger" in n}
    robot = load_robot_model(panda.urdf, locked_joints=fingers, required_frames=["panda_hand"])
    assert robot.nv == 7 and all("finger" not in n for n in robot.joint_names)
    assert math.isfinite(robot.total_mass) and robot.total_mass > 5
