"""The native model update (whole_body_controller/native/model_update.cpp through
native_update.py) against Pinocchio's and coal's Python calls (RobotState.update without it):
every buffer it writes bit for bit on random states of the LWR with an obstacle and of the Panda
without one; the orientation error by the C++ log3 against pin.log3; the controller's torques
with and without it on the closed loop (1e-9 N m, as any compiled path against its reference);
the Python path when the C call fails or cannot cover the state."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from controller_helpers import DT, Q0, lwr, panda, panda_frame, tip_pose
from whole_body_controller import native_update
from whole_body_controller.bound_inputs import ObstacleState
from whole_body_controller.config import ControllerConfig
from whole_body_controller.controller import WholeBodyController
from whole_body_controller.robot_state import RobotState

numba_kernels = pytest.importorskip("whole_body_controller.compiled")


def _buildable() -> bool:
    """setup.py builds the extension where a C++ compiler and the cmeel headers are."""
    return shutil.which("c++") is not None and any(
        (Path(p) / "cmeel.prefix" / "include" / "eigen3").is_dir() for p in sys.path)


def test_the_extension_is_built_where_it_can_be():
    if not _buildable():
        pytest.skip("no C++ compiler or no cmeel Eigen headers: the Python path is the only one")
    assert native_update.available(), "setup.py's optional extension did not build (see its log)"


needs_native = pytest.mark.skipif(not native_update.available(), reason="extension not built")


def _states(robot, n, seed):
    rng = np.random.default_rng(seed)
    lo, hi = robot.limits.q_min, robot.limits.q_max
    for _ in range(n):
        yield rng.uniform(lo, hi), rng.uniform(-2.0, 2.0, robot.nv), rng.uniform(-0.6, 0.9, 3)


def _assert_same_buffers(a: RobotState, b: RobotState, where):
    for name in native_update.OUTPUTS + ("pair_normal", "pair_jacobian", "pair_velocity",
                                            "pair_bias", "pair_active"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(x, y), (where, name, np.max(np.abs(np.asarray(x, float) - y)))
    assert a.obstacles.keys() == b.obstacles.keys(), where


@needs_native
def test_the_start_up_probe_leaves_no_values_in_the_pair_buffers():
    """native_update.create's probe (agrees_with_python) ran the state on a probe q near two
    obstacles: afterwards every eq. 8 buffer is zero and no obstacle is held, as in a state
    that never saw the probe."""
    robot = lwr()
    probed = RobotState(robot, ["tool_tip"], ["obstacle_1", "obstacle_2"], kernels=numba_kernels,
                        native=True)
    assert probed.native is not None
    for name in ("pair_distance", "pair_witness", "pair_normal", "pair_jacobian",
                 "pair_velocity", "pair_bias", "pair_active"):
        assert not np.any(getattr(probed, name)), name
    assert probed.obstacles == {}


@needs_native
def test_the_native_update_writes_what_the_python_calls_write_bit_for_bit():
    robot = lwr()
    native = RobotState(robot, ["tool_tip"], ["obstacle_1", "obstacle_2"], kernels=numba_kernels,
                        native=True)
    python = RobotState(robot, ["tool_tip"], ["obstacle_1", "obstacle_2"], kernels=numba_kernels)
    assert native.native is not None and python.native is None
    radii = {"obstacle_1": 0.05, "obstacle_2": 0.1}
    for k, (q, qd, c) in enumerate(_states(robot, 300, 1)):
        # obstacle_2 present on every third state only (its rows then stale in both)
        centres = {"obstacle_1": c, **({"obstacle_2": c[::-1].copy()} if k % 3 == 0 else {})}
        native.update(q, qd, centres, radii)
        python.update(q, qd, centres, radii)
        _assert_same_buffers(native, python, k)
        assert native.q is not python.q and np.array_equal(native.q, q)
    # no obstacle at all this tick, then the frames only
    native.update(Q0, np.zeros(7), {}, {})
    python.update(Q0, np.zeros(7), {}, {})
    _assert_same_buffers(native, python, "none")
    assert native.obstacles == {}


@needs_native
def test_several_frames_obstacles_and_an_unknown_id_bit_for_bit():
    robot = lwr()
    frames = ["link_2", "link_4", "link_5", "link_6", "link_7", "tool_tip"]
    ids = ["a", "b", "c"]
    native = RobotState(robot, frames, ids, kernels=numba_kernels, native=True)
    python = RobotState(robot, frames, ids, kernels=numba_kernels)
    assert native.native is not None and len(native.frame_names) == 6
    rng = np.random.default_rng(5)
    for k, (q, qd, c) in enumerate(_states(robot, 100, 4)):
        centres = {oid: c + 0.1 * i for i, oid in enumerate(ids) if rng.random() < 0.6}
        centres["not_an_obstacle_of_this_state"] = c     # ignored by both
        radii = dict.fromkeys(ids, 0.05)
        native.update(q, qd, centres, radii)
        python.update(q, qd, centres, radii)
        assert native.obstacles.keys() == python.obstacles.keys() == set(centres) - {
            "not_an_obstacle_of_this_state"}
        _assert_same_buffers(native, python, k)


@needs_native
def test_a_state_of_the_wrong_shape_raises_instead_of_broadcasting():
    state = RobotState(lwr(), ["tool_tip"], [], native=True)
    with pytest.raises(ValueError, match="shape"):
        state.update(np.zeros(1), np.zeros(7))


@needs_native
def test_a_build_of_another_source_or_pin_is_not_used(monkeypatch):
    assert native_update._matches_this_install()
    monkeypatch.setattr(native_update._model_update, "build_info",
                        lambda: (native_update.ABI - 1, "4.1.0", "3.0.3"))
    assert not native_update._matches_this_install()
    import pinocchio
    monkeypatch.setattr(native_update._model_update, "build_info",
                        lambda: (native_update.ABI, pinocchio.__version__ + ".dev", "3.0.3"))
    assert not native_update._matches_this_install()


@needs_native
def test_objects_seen_otherwise_from_cpp_raise_before_any_write(monkeypatch):
    real = native_update._model_update.make_context

    def other_view(*args):
        *rest, expect = args
        return real(*rest, [expect[0], expect[1], expect[2] + 8, expect[3]])   # data.M elsewhere

    monkeypatch.setattr(native_update._model_update, "make_context", other_view)
    with pytest.warns(RuntimeWarning, match="not the ones seen from Python"):
        state = RobotState(lwr(), ["tool_tip"], ["o"], kernels=numba_kernels, native=True)
    assert state.native is None


def test_after_the_warm_up_a_tick_with_read_only_centres_compiles_nothing():
    """The runtime's obstacle centres are rows of SmoothedObstacles.at's read-only arrays: numba
    compiles a kernel per argument type, so none of them may reach a kernel as they are (a real
    tick would pay a compilation of seconds); several obstacles in one tick, one of them far."""
    ctrl = WholeBodyController(lwr(), ControllerConfig(obstacle_ids=["a", "b", "c"],
                                                       obstacle_radii=[0.05] * 3), compiled=True)
    before = {name: len(getattr(numba_kernels, name).signatures)
              for name in ("obstacle_pairs", "build_qp", "daqp_prepare", "active_set")}
    obstacles = {}
    for oid, centre in (("a", [0.3, 0.0, 0.8]), ("b", [0.0, 0.3, 0.6]), ("c", [5.0, 5.0, 5.0])):
        c = np.array(centre)
        c.setflags(write=False)
        obstacles[oid] = ObstacleState(c, np.zeros(3), np.zeros(3), 0.05, 0.0)
    res = ctrl.tick(0.0, Q0, np.zeros(7), obstacles)
    assert res.fallback == "none" and set(res.min_distance) == {"a", "b", "c"}
    assert {name: len(getattr(numba_kernels, name).signatures) for name in before} == before


@needs_native
def test_the_native_update_without_obstacles_on_a_second_robot():
    robot = panda()
    frame = panda_frame(robot)
    native = RobotState(robot, [frame], [], native=True)
    python = RobotState(robot, [frame], [])
    assert native.native is not None
    for k, (q, qd, _) in enumerate(_states(robot, 100, 2)):
        native.update(q, qd)
        python.update(q, qd)
        _assert_same_buffers(native, python, k)
    # with obstacles the Panda's meshes take the Python broadphase path: no native update
    assert RobotState(robot, [frame], ["o"], kernels=numba_kernels, native=True).native is None


@needs_native
def test_a_failed_c_call_falls_back_to_the_python_calls():
    robot = lwr()
    state = RobotState(robot, ["tool_tip"], ["obstacle_1"], kernels=numba_kernels, native=True)
    python = RobotState(robot, ["tool_tip"], ["obstacle_1"], kernels=numba_kernels)
    state.native._call = lambda: 1           # as when Pinocchio or coal throws in C++
    centres = {"obstacle_1": np.array([0.4, 0.1, 0.5])}
    state.update(Q0, np.full(7, 0.1), centres, {"obstacle_1": 0.05})
    python.update(Q0, np.full(7, 0.1), centres, {"obstacle_1": 0.05})
    _assert_same_buffers(state, python, "fallback")


@needs_native
def test_a_disagreeing_extension_is_not_used(monkeypatch):
    real = native_update.NativeUpdate.update

    def off_by_a_bit(self):
        out = real(self)
        objects, buffers = self._held
        buffers[2][0, 0] += 1e-6                # the state's frame_position
        return out

    monkeypatch.setattr(native_update.NativeUpdate, "update", off_by_a_bit)
    with pytest.warns(RuntimeWarning, match="disagrees"):
        state = RobotState(lwr(), ["tool_tip"], [], native=True)
    assert state.native is None


@needs_native
def test_an_extension_that_cannot_bind_the_objects_is_not_used(monkeypatch):
    def no_converter(*args):
        raise TypeError("No registered converter was able to extract a C++ reference")

    monkeypatch.setattr(native_update._model_update, "make_context", no_converter)
    with pytest.warns(RuntimeWarning, match="cannot bind"):
        state = RobotState(lwr(), ["tool_tip"], [], native=True)
    assert state.native is None
    state.update(Q0, np.zeros(7))          # the Python path
    assert np.isfinite(state.M).all()


@needs_native
def test_the_c_log3_is_pinocchios_log3():
    robot = lwr()
    ctrl = WholeBodyController(robot, ControllerConfig(), compiled=True)
    build = ctrl.compiled
    assert build.lay[build.k.ROTATION_ERROR] != 0
    rng = np.random.default_rng(3)
    for k in range(50):
        q = rng.uniform(robot.limits.q_min, robot.limits.q_max)
        ctrl.tick(k * DT, q, np.zeros(7))
        fs = ctrl.state.frames["tool_tip"]
        want = pin.log3(ctrl.reference.rotation @ fs.rotation.T)
        np.testing.assert_allclose(ctrl.frame_task.last_error[3:], want, rtol=0, atol=1e-12)
        assert np.linalg.norm(want) > 1e-3 or k == 0     # a real rotation error, not zero


@needs_native
@pytest.mark.parametrize("mode", ["motion", "force"])
def test_the_same_torques_with_and_without_it_on_the_closed_loop(mode):
    robot = lwr()
    cfg = ControllerConfig(task_mode=mode, coupled_bound_matrix=[1.0],
                           coupled_bound_ids=["contact_total"], obstacle_ids=["obstacle_1"],
                           obstacle_radii=[0.05])
    fast = WholeBodyController(robot, cfg, compiled=True)
    plain = WholeBodyController(robot, cfg, compiled=True, native=False)
    assert fast.state.native is not None and plain.state.native is None
    assert plain.compiled.lay[plain.compiled.k.ROTATION_ERROR] == 0
    m, d = robot.model, robot.model.createData()
    q, qd = Q0.copy(), np.zeros(7)
    limits = {"contact_normal": 30.0, "contact_total": 50.0}
    worst, rows_on = 0.0, 0
    offset = 0.12 if mode == "motion" else 0.25   # held in force mode: the sphere stays clear
    for k in range(400):
        t = k * DT
        c = tip_pose(robot, Q0).translation + np.array([0.0, offset - 0.1 * np.sin(2 * t), 0.02])
        obstacles = {} if 150 <= k < 160 else {"obstacle_1": ObstacleState(
            c, np.array([0.0, -0.2 * np.cos(2 * t), 0.0]), np.zeros(3), 0.05, 0.0)}
        a = fast.tick(t, q, qd, obstacles, limits)
        b = plain.tick(t, q, qd, obstacles, limits)
        assert a.fallback == b.fallback == "none", k
        worst = max(worst, float(np.max(np.abs(a.tau - b.tau))))
        rows_on += bool(fast.state.obstacles) and bool(fast.state.pair_active.any())
        qdd = np.zeros(7) if mode == "force" else pin.aba(m, d, q, qd, b.tau)
        qd = qd + DT * qdd
        q = q + DT * qd
    assert worst <= 1e-9
    assert rows_on > 100          # the obstacle's rows were in the QP on many ticks


def test_the_bound_kernel_arguments_follow_the_solvers_binding():
    """The compiled build binds its arrays once per (problem, weights, DAQP binding): a build with
    DAQP's C call unbound in between (as controller_tick.py's stage timing does) neither solves
    nor breaks the next ticks, which give the torques of a controller never unbound."""
    robot = lwr()
    cfg = ControllerConfig(obstacle_ids=["obstacle_1"], obstacle_radii=[0.05])
    a, b = (WholeBodyController(robot, cfg, compiled=True) for _ in range(2))
    centre = tip_pose(robot, Q0).translation + np.array([0.0, 0.12, 0.0])
    obstacles = {"obstacle_1": ObstacleState(centre, np.zeros(3), np.zeros(3), 0.05, 0.0)}
    for k in range(20):
        t = k * DT
        ra, rb = a.tick(t, Q0, np.zeros(7), obstacles), b.tick(t, Q0, np.zeros(7), obstacles)
        assert ra.fallback == rb.fallback == "none"
        np.testing.assert_array_equal(ra.tau, rb.tau)
        bound, a.solver.native = a.solver.native, None
        a.build_qp(t, obstacles, {})           # prepares only: DAQP's C call is not bound now
        assert a.compiled.lay[a.compiled.k.DAQP] == a.compiled.k.DAQP_PREPARE
        a.solver.discard_prepared()
        a.solver.native = bound
