"""A state answered late in real time is answered where the arm is by then (late_state): the
tick of ControllerRuntime.answers(now) equals the tick of the state advanced by hand,
q̂ = q + q̇ h + ½ q̈_prev h², q̂̇ = q̇ + q̈_prev h at t + h, h = min(age, late_state_horizon);
a state at most half a step old, lockstep (now None) or a horizon of 0 change nothing."""

from __future__ import annotations

import numpy as np
import pytest

from controller_helpers import OBSTACLE_1, Q0, lwr, smoothed_obstacle_msg, tip_pose
from whole_body_controller.config import ControllerConfig
from whole_body_controller.late_state import ClockMismatch, late_horizon
from whole_body_controller.lockstep import PendingState
from whole_body_controller.runtime import ControllerRuntime

QD = np.array([0.3, -0.2, 0.1, 0.4, -0.3, 0.2, 0.5])


@pytest.fixture(scope="module")
def robot():
    return lwr()


def _runtime(robot, **kw):
    """Real time, one obstacle 0.2 m beside the tool, three ticks done (a q̈_prev of its own)."""
    rt = ControllerRuntime(robot, ControllerConfig(**{"lockstep": False, **OBSTACLE_1, **kw}))
    centre = tip_pose(robot, Q0).translation + np.array([0.0, 0.2, 0.0])
    rt.set_obstacles(smoothed_obstacle_msg(0.0, ["obstacle_1"], [centre]))
    for k in range(3):
        res, issues = rt.tick(0.001 * k, Q0 + QD * 0.001 * k, QD)
        assert res.fallback == "none" and not issues
    return rt


def _answer(rt, stamp, q, qd, now):
    rt.receive(PendingState(stamp, q, qd, arrived=0.0))
    [(_, result, _)] = list(rt.answers(now=now))
    return result


def test_the_horizon():
    dt = 0.001
    assert late_horizon(0.010, None, dt, 0.005) == 0.0          # lockstep: not known
    assert late_horizon(0.010, 0.0104, dt, 0.005) == 0.0        # under half a step: on time
    assert late_horizon(0.010, 0.009, dt, 0.005) == 0.0         # the clock behind the state
    assert late_horizon(0.010, 0.013, dt, 0.005) == pytest.approx(0.003)
    assert late_horizon(0.010, 0.050, dt, 0.005) == 0.005       # at most the horizon
    assert late_horizon(0.010, 0.013, dt, 0.0) == 0.0           # off
    with pytest.raises(ClockMismatch):                          # wall clock against sim stamps
        late_horizon(0.010, 1.8e9, dt, 0.005)


def test_a_state_of_another_clock_is_answered_as_it_is_with_a_warning(robot):
    rt, by_hand = _runtime(robot), _runtime(robot)
    rt.receive(PendingState(0.003, Q0, QD, arrived=0.0))
    [(_, result, issues)] = list(rt.answers(now=1.8e9))
    expected, _ = by_hand.tick(0.003, Q0, QD)
    assert np.array_equal(result.tau, expected.tau) and rt.controller.counters.late_states == 0
    assert [i.key for i in issues] == ["late_state"] and "use_sim_time" in issues[0].message


@pytest.mark.parametrize("age, horizon", [(0.003, 0.005), (0.02, 0.005)])
def test_a_late_state_is_answered_where_the_arm_is(robot, age, horizon):
    late, by_hand = _runtime(robot, late_state_horizon=horizon), _runtime(robot)
    stamp, q = 0.003, Q0 + QD * 0.003
    qdd = by_hand.controller.qdd_prev.copy()
    assert np.linalg.norm(qdd) > 1.0 and np.array_equal(qdd, late.controller.qdd_prev)
    h = min(age, horizon)
    result = _answer(late, stamp, q, QD, now=stamp + age)
    expected, _ = by_hand.tick(stamp + h, q + QD * h + 0.5 * h * h * qdd, QD + qdd * h)
    assert np.array_equal(result.tau, expected.tau)
    assert result.min_distance == expected.min_distance
    assert late.controller.counters.late_states == 1
    as_it_was, _ = _runtime(robot).tick(stamp, q, QD)
    assert not np.allclose(result.tau, as_it_was.tau, atol=1e-6)


@pytest.mark.parametrize("now, kw", [(0.0035, {}), (None, {}), (0.010, {"late_state_horizon": 0.0})])
def test_on_time_lockstep_or_off_answers_the_state_as_it_is(robot, now, kw):
    rt, by_hand = _runtime(robot, **kw), _runtime(robot, **kw)
    stamp, q = 0.003, Q0 + QD * 0.003
    result = _answer(rt, stamp, q, QD, now=now)
    expected, _ = by_hand.tick(stamp, q, QD)
    assert np.array_equal(result.tau, expected.tau)
    assert rt.controller.counters.late_states == 0
