"""The compiled hot path (whole_body_controller.compiled, numba) against the NumPy reference:
the same QP and the same torques (1e-9 N m) on the closed-loop states of E2 and E1, with a
moving obstacle, a live parameter change, a missing obstacle and the centre inside a primitive
(the kernel's fallback to the reference)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controller_helpers import DT, Q0, lwr, tip_pose
from whole_body_controller.bound_inputs import ObstacleState
from whole_body_controller.config import ControllerConfig
from whole_body_controller.controller import WholeBodyController
from whole_body_controller.robot_state import RobotState

pytest.importorskip("numba")

LIMITS = {"contact_normal": 30.0, "contact_total": 50.0}


def _config(mode: str) -> ControllerConfig:
    return ControllerConfig(task_mode=mode, coupled_bound_matrix=[1.0],
                            coupled_bound_ids=["contact_total"], obstacle_ids=["obstacle_1"],
                            obstacle_radii=[0.05])


def _obstacle(robot, t: float, offset: float) -> dict:
    """A sphere moving along y past the tool (its rows switch on and off)."""
    c = tip_pose(robot, Q0).translation + np.array([0.0, offset - 0.1 * np.sin(2.0 * t), 0.02])
    return {"obstacle_1": ObstacleState(c, np.array([0.0, -0.2 * np.cos(2.0 * t), 0.0]),
                                        np.array([0.0, 0.4 * np.sin(2.0 * t), 0.0]), 0.05, 0.01)}


def _pair(mode: str):
    robot = lwr()
    cfg = _config(mode)
    return robot, WholeBodyController(robot, cfg, compiled=True), \
        WholeBodyController(robot, cfg, compiled=False)


def _closed_loop(mode: str, n: int, changes=None):
    """Both controllers on the states of the reference's own closed loop (ABA, 1 ms); yields
    (k, compiled result, reference result, compiled controller, reference controller)."""
    robot, fast, ref = _pair(mode)
    assert fast.compiled is not None and ref.compiled is None
    m, d = robot.model, robot.model.createData()
    q, qd = Q0.copy(), np.zeros(7)
    for k in range(n):
        t = k * DT
        if changes and k in changes:
            for c in (fast, ref):
                c.reconfigure(c.config.replace(**changes[k]))
        # a gap: the rows off; in force mode (the state held) the sphere stays clear of the tool
        obstacles = {} if 150 <= k < 160 else _obstacle(robot, t, 0.12 if mode == "motion" else 0.25)
        a = fast.tick(t, q, qd, obstacles, LIMITS)
        b = ref.tick(t, q, qd, obstacles, LIMITS)
        yield k, a, b, fast, ref
        qdd = pin.aba(m, d, q, qd, b.tau)
        if mode == "force":
            qdd[:] = 0.0                      # hold the state (the contact is not simulated)
        qd = qd + DT * qdd
        q = q + DT * qd


@pytest.mark.parametrize("mode", ["motion", "force"])
def test_same_torques_and_problem_on_the_closed_loop(mode):
    worst = 0.0
    for k, a, b, fast, ref in _closed_loop(mode, 400, changes={250: {"kp_position": 300.0,
                                                                     "safety_distance": 0.02}}):
        assert a.fallback == b.fallback == "none", (k, a.status, b.status)
        worst = max(worst, float(np.max(np.abs(a.tau - b.tau))))
        assert np.max(np.abs(a.tau - b.tau)) <= 1e-9, k
        assert a.min_distance.keys() == b.min_distance.keys()
        for oid in a.min_distance:
            assert a.min_distance[oid] == pytest.approx(b.min_distance[oid], abs=1e-12)
        np.testing.assert_allclose(a.task_error, b.task_error, atol=1e-12)
        pa, pb = fast.problem, ref.problem
        for name in ("P", "q", "A"):
            np.testing.assert_allclose(getattr(pa, name), getattr(pb, name), rtol=1e-12,
                                       atol=1e-9, err_msg=f"{name} at tick {k}")
        for name in ("l", "u"):
            x, y = getattr(pa, name), getattr(pb, name)
            assert np.array_equal(np.isinf(x), np.isinf(y)), (name, k)
            fin = np.isfinite(y)
            np.testing.assert_allclose(x[fin], y[fin], rtol=1e-12, atol=1e-9)
    assert worst < 1e-9


def test_kernel_falls_back_to_the_reference_inside_a_primitive():
    """A centre on the robot (‖p - c‖ < 1e-9 for a pair): coal's normal is used, as the reference."""
    robot = lwr()
    rng = np.random.default_rng(7)
    fast = RobotState(robot, ["tool_tip"], ["o"], 0.2, kernels=pytest.importorskip(
        "whole_body_controller.compiled"))
    ref = RobotState(robot, ["tool_tip"], ["o"], 0.2)
    q, qd = Q0 + rng.uniform(-0.1, 0.1, 7), rng.uniform(-0.5, 0.5, 7)
    centre = tip_pose(robot, q).translation      # inside the tool's primitive
    fast.update(q, qd, {"o": centre}, {"o": 0.05})
    ref.update(q, qd, {"o": centre}, {"o": 0.05})
    a, b = fast.obstacles["o"], ref.obstacles["o"]
    for name in ("distance", "normal", "witness", "jacobian", "velocity", "bias", "active"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=1e-12, err_msg=name)


def test_numpy_path_when_numba_is_refused():
    robot = lwr()
    ctrl = WholeBodyController(robot, _config("motion"), compiled=False)
    assert ctrl.compiled is None and ctrl.state.kernels is None and ctrl.solver.kernels is None


def test_each_piece_hands_its_numbers_and_the_build_holds_no_layout_of_theirs():
    """Every piece that writes per tick has its own kernel and is in the build's list (the
    torque limit writes nothing per tick: none); the build's workspace holds exactly what each
    piece packs; the compiled modules keep no constant of a piece's layout (a row count, an
    index into a piece's numbers): their module-level integers are the build's own."""
    compiled = pytest.importorskip("whole_body_controller.compiled")
    from whole_body_controller import compiled_build
    ctrl = WholeBodyController(lwr(), _config("force"), compiled=True)
    listed = {id(getattr(ctrl, name)) for name, _cls in compiled.PIECES}
    for piece in (*ctrl.tasks, *ctrl.constraints, ctrl.reference):
        assert (type(piece).kernel is not None) == (id(piece) in listed), type(piece).__name__
    for (name, cls), view in zip(compiled.PIECES, ctrl.compiled._numbers):
        piece = getattr(ctrl, name)
        assert isinstance(piece, cls)
        np.testing.assert_array_equal(view, piece.numbers(ctrl.state), err_msg=name)
    own = {"DAQP", "ROTATION_ERROR", "TASK_FRAME", "NO_SOLVER", "DAQP_PREPARE", "DAQP_SOLVE",
           "FN"}
    for module in (compiled, compiled_build):
        ints = {n for n, v in vars(module).items() if type(v) is int and not n.startswith("__")}
        assert ints <= own, (module.__name__, ints - own)
