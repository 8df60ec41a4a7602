"""Bad input to the core: every case gives a finite torque within the limits, an issue (the
node's diagnostic) and no exception; stale bounds give the documented conservative behaviour."""

from __future__ import annotations

import numpy as np
import pytest

from controller_helpers import OBSTACLE_1, Q0, force_limits, lwr, smoothed_obstacle_msg, tip_pose
from smooth_constraint_control.contract.bounds import SmoothedObstacles
from whole_body_controller.bound_inputs import ERROR, WARN, ObstacleState
from whole_body_controller.config import ControllerConfig
from whole_body_controller.runtime import ControllerRuntime


@pytest.fixture(scope="module")
def robot():
    return lwr()


def _runtime(robot, **kw):
    rt = ControllerRuntime(robot, ControllerConfig(**{"bound_timeout": 0.1, **OBSTACLE_1, **kw}))
    centre = tip_pose(robot, Q0).translation + np.array([0.0, 0.4, 0.0])
    rt.set_obstacles(smoothed_obstacle_msg(0.0, ["obstacle_1"], [centre]))
    rt.set_force_limits(force_limits(0.0, ["contact_normal"], [50.0]))
    res, issues = rt.tick(0.0, Q0, np.zeros(7))   # one good tick: τ_prev, last good q
    assert res.fallback == "none" and not issues
    return rt


def _ok_torque(robot, res):
    assert np.all(np.isfinite(res.tau)) and res.tau.shape == (7,)
    assert np.all(np.abs(res.tau) <= robot.limits.tau_max)


@pytest.mark.parametrize("q, qd", [
    (np.full(7, np.nan), np.zeros(7)),
    (Q0, np.array([0, 0, np.inf, 0, 0, 0, 0.0])),
    (Q0[:5], np.zeros(5)),
    (np.concatenate([Q0, [0.0]]), np.zeros(8)),
])
def test_bad_state_gives_safe_command(robot, q, qd):
    rt = _runtime(robot)
    before = rt.controller.counters.safe_commands
    res, issues = rt.tick(0.001, q, qd)
    _ok_torque(robot, res)
    assert res.fallback == "safe" and res.reason
    assert rt.controller.counters.safe_commands == before + 1
    assert any(i.level == ERROR and i.key == "qp" for i in issues)
    # the safe command is torque-rate limited from the last good torque
    step = rt.config.safe_torque_rate * rt.config.dt
    assert np.all(np.abs(res.tau - rt.controller.tau_prev) <= step + 1e-12)


def test_safe_command_converges_to_gravity_hold(robot):
    import pinocchio as pin
    rt = _runtime(robot)
    for _ in range(400):
        res, _ = rt.tick(0.001, np.full(7, np.nan), np.zeros(7))
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), Q0)
    assert np.allclose(res.tau, np.clip(g, -robot.limits.tau_max, robot.limits.tau_max), atol=1e-9)


def test_nan_in_obstacle_state_given_to_the_core(robot):
    rt = _runtime(robot)
    bad = ObstacleState(np.array([np.nan, 0, 0]), np.zeros(3), np.zeros(3), 0.05, 0.0)
    res = rt.controller.tick(0.001, Q0, np.zeros(7), {"obstacle_1": bad})
    _ok_torque(robot, res)
    assert res.fallback != "none"


@pytest.mark.parametrize("centre, velocity, why", [
    (np.array([0.5, 0.0]), np.zeros(3), "not 3 numbers"),          # one short
    (np.array([0.5]), np.zeros(3), "not 3 numbers"),               # would broadcast into a row
    (0.5, np.zeros(3), "not 3 numbers"),                           # a number, not a centre
    (np.zeros(3), np.array([0.0, np.inf, 0.0]), "non-finite"),
    (np.array(["a", "b", "c"]), np.zeros(3), "not numbers")])
def test_an_obstacle_of_the_wrong_shape_or_kind_gives_the_safe_command(robot, centre, velocity, why):
    """The core's own check of what a caller hands the tick (the runtime's messages are checked
    before): the safe command, its reason naming the obstacle, never a row broadcast from one
    number."""
    rt = _runtime(robot)
    bad = ObstacleState(centre, velocity, np.zeros(3), 0.05, 0.0)
    res = rt.controller.tick(0.001, Q0, np.zeros(7), {"obstacle_1": bad})
    _ok_torque(robot, res)
    assert res.fallback == "safe" and "obstacle_1" in res.reason and why in res.reason, res.reason


@pytest.mark.parametrize("case", ["nan", "unknown_id", "future", "past"])
def test_bad_smoothed_obstacles_ignored(robot, case):
    rt = _runtime(robot)
    held = rt.bounds.obstacles
    centre = tip_pose(robot, Q0).translation
    if case == "nan":
        msg = smoothed_obstacle_msg(0.001, ["obstacle_1"], [[np.nan, 0.0, 0.0]])
    elif case == "unknown_id":
        msg = smoothed_obstacle_msg(0.001, ["obstacle_1", "ghost"], [centre + [0, 0.4, 0], centre])
    elif case == "future":
        msg = smoothed_obstacle_msg(5.0, ["obstacle_1"], [centre])
    else:
        msg = smoothed_obstacle_msg(-1.0, ["obstacle_1"], [centre])
    issues = rt.set_obstacles(msg)
    assert issues and all(i.level == WARN for i in issues), issues
    if case == "unknown_id":
        assert rt.bounds.obstacles is msg   # accepted; the unknown id is ignored
    else:
        assert rt.bounds.obstacles is held  # last good value kept
    res, _ = rt.tick(0.002, Q0, np.zeros(7))
    _ok_torque(robot, res)
    assert res.fallback == "none"


def test_bad_force_limits_ignored(robot):
    rt = _runtime(robot, task_mode="force")
    held = rt.bounds.force
    assert rt.set_force_limits(force_limits(0.001, ["contact_normal"], [np.nan]))[0].level == WARN
    assert rt.set_force_limits(force_limits(9.0, ["contact_normal"], [10.0]))[0].level == WARN
    assert rt.bounds.force is held
    issues = rt.set_force_limits(force_limits(0.001, ["contact_normal", "other"], [30.0, 1.0]))
    assert any("unknown bound ids" in i.message for i in issues)
    res, issues = rt.tick(0.002, Q0, np.zeros(7))
    _ok_torque(robot, res)
    assert res.forces[0][2] == pytest.approx(20.0, abs=1e-3)


def test_stale_force_limit_becomes_zero(robot):
    rt = _runtime(robot, task_mode="force")
    res, issues = rt.tick(0.5, Q0, np.zeros(7))   # last limit stamped 0.0, timeout 0.1 s
    _ok_torque(robot, res)
    assert any(i.level == ERROR and "stale" in i.message for i in issues)
    assert abs(res.forces[0][2]) <= 1e-4          # conservative: f̄ = 0
    assert res.active == []                       # the runtime computes it on demand:
    assert "contact_force_bound[contact_normal]" in rt.controller.last_active_set()


def test_stale_obstacle_held_and_inflated(robot):
    rt = _runtime(robot)
    # a moving smoothed obstacle, then silence
    c0 = tip_pose(robot, Q0).translation + np.array([0.0, 0.4, 0.0])
    rt.set_obstacles(SmoothedObstacles(0.001, ["obstacle_1"], [0.0], c0.reshape(1, 1, 3),
                                       np.array([[[0.0, -1.0, 0.0]]]), np.zeros((1, 1, 3))))
    obstacles, _, issues = rt.bounds.evaluate(0.05)
    last = obstacles["obstacle_1"].centre.copy()
    obstacles, _, issues = rt.bounds.evaluate(0.5)
    st = obstacles["obstacle_1"]
    assert any(i.level == ERROR for i in issues)
    assert st.stale and np.allclose(st.centre, last) and np.allclose(st.velocity, 0)
    assert st.radius == pytest.approx(0.05 + rt.bounds.stale_inflation)
    res, _ = rt.tick(0.5, Q0, np.zeros(7))
    _ok_torque(robot, res)


def test_never_received_bounds(robot):
    rt = ControllerRuntime(robot, ControllerConfig(task_mode="force", **OBSTACLE_1))
    res, issues = rt.tick(0.0, Q0, np.zeros(7))
    _ok_torque(robot, res)
    keys = {i.key for i in issues if i.level == ERROR}
    assert {"smoothed_force_limits", "smoothed_obstacles"} <= keys
    assert abs(res.forces[0][2]) <= 1e-4   # no limit received: f̄ = 0


def test_infeasible_qp_uses_slack(robot):
    """An obstacle already 2 cm inside the tool: the hard QP cannot satisfy eq. 8 within the
    torque limits; the relaxed QP answers, the slack is reported, τ within the limits."""
    rt = _runtime(robot)
    tip = tip_pose(robot, Q0).translation
    centre = tip + np.array([0.0, 0.0, 0.02]) + np.array([0.0, 0.05, 0.0])
    rt.set_obstacles(smoothed_obstacle_msg(0.001, ["obstacle_1"], [centre], [[0.0, -3.0, 0.0]]))
    res, issues = rt.tick(0.001, Q0, np.zeros(7))
    _ok_torque(robot, res)
    assert res.fallback == "slack" and res.slack_max > 1e-3
    assert rt.controller.counters.slack_used == 1 and rt.controller.counters.hard_failures == 1
    assert any(i.key == "qp" for i in issues)


def test_a_ragged_obstacle_among_many_is_refused_not_shifted(robot):
    """Nine obstacles (the stacked path of ObstacleBatch.gather): one with a centre of two
    numbers and a velocity of four. Their concatenation has the right length; the gather must
    still refuse it (the velocity's first number never becomes the centre's z)."""
    from whole_body_controller.controller import WholeBodyController
    ids = [f"o{i}" for i in range(9)]
    ctrl = WholeBodyController(robot, ControllerConfig(obstacle_ids=ids, obstacle_radii=[0.05] * 9))
    far = {oid: ObstacleState(np.array([5.0, 5.0, 1.0 + i]), np.zeros(3), np.zeros(3), 0.05, 0.0)
           for i, oid in enumerate(ids)}
    assert ctrl.tick(0.0, Q0, np.zeros(7), far).fallback == "none"
    far["o0"] = ObstacleState(np.array([5.0, 5.0]), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3),
                              0.05, 0.0)
    res = ctrl.tick(0.001, Q0, np.zeros(7), far)
    _ok_torque(robot, res)
    assert res.fallback == "safe" and "'o0'" in res.reason and "not 3 numbers" in res.reason
