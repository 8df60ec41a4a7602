"""Each bad input of the smoother's contract at the core (and, for the lengths, at the message conversion): a
clear reason or a reported event, the last good preview kept, the next steps finite, no
exception."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import Transform, Vector3
from trajectory_msgs.msg import (JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory,
                                 MultiDOFJointTrajectoryPoint)

from constraint_smoother.smoother import ConstraintSmoother
from smoother_helpers import smoother_config
from smooth_constraint_control.contract.bound_msgs import (MessageError, force_preview_from_msg,
                                                           obstacle_preview_from_msg)
from smooth_constraint_control.contract.bounds import ForceLimitPreview, ObstaclePreview

T = 0.01
FID, OID = ("contact_normal",), ("obstacle_1",)
C = np.array([0.5, 0.3, 0.2])


def good_force(t, value=30.0):
    return ForceLimitPreview(t, FID, [0.0, 0.3], [[value], [value - 5.0]])


def good_obstacle(t):
    return ObstaclePreview(t, OID, [0.0, 0.3], np.array([[C], [C - [0, 0.1, 0]]]))


@pytest.fixture(params=["mpc", "mpc_dynamic", "none", "linear_ramp"])
def smoother(request):
    s = ConstraintSmoother(smoother_config(method=request.param, preview_horizon=0.5))
    for k in range(5):
        t = k * T
        assert s.set_force_preview(good_force(t), now=t) is None
        assert s.set_obstacle_preview(good_obstacle(t), now=t) is None
        s.step_force(t)
        s.step_obstacles(t)
    s.pop_events()
    return s


def still_working(s, t):
    f, o = s.step_force(t), s.step_obstacles(t)
    assert np.all(np.isfinite(f.values)) and np.all(np.isfinite(f.rates))
    assert np.all(np.isfinite(o.positions)) and np.all(np.isfinite(o.velocities))
    assert f.values[0, 0] <= 30.0 + 1e-9


BAD_FORCE = {
    "nan": (lambda t: ForceLimitPreview(t, FID, [0.0, 0.1], [[np.nan], [20.0]]), "NaN"),
    "inf": (lambda t: ForceLimitPreview(t, FID, [0.0, 0.1], [[20.0], [np.inf]]), "NaN or inf"),
    "empty": (lambda t: ForceLimitPreview(t, FID, np.zeros(0), np.zeros((0, 1))), "empty"),
    "non-monotonic": (lambda t: ForceLimitPreview(t, FID, [0.0, 0.2, 0.1], [[20.0], [10.0], [5.0]]),
                      "not increasing"),
    "future": (lambda t: good_force(t + 0.9), "ahead of sim time"),
    "huge": (lambda t: ForceLimitPreview(t, FID, [0.0, 0.1], [[20.0], [1e300]]), "above max_force_limit"),
    "too many points": (lambda t: ForceLimitPreview(t, FID, np.arange(1001) * 1e-3, np.full((1001, 1), 20.0)),
                        "more than max_preview_points"),
    "past": (lambda t: good_force(t - 3.0), "in the past"),
    "older than the last": (lambda t: good_force(t - 0.02), "older than the last good"),
    "id vanished": (lambda t: ForceLimitPreview(t, ("other",), [0.0], [[20.0]]), "missing"),
    "negative": (lambda t: ForceLimitPreview(t, FID, [0.0, 0.1], [[20.0], [-1.0]]), "negative"),
}


BAD_OBSTACLE = {
    "nan": (lambda t: ObstaclePreview(t, OID, [0.0], np.array([[[np.nan, 0, 0]]])), "NaN"),
    "inf": (lambda t: ObstaclePreview(t, OID, [0.0], np.array([[[0, -np.inf, 0]]])), "NaN or inf"),
    "empty": (lambda t: ObstaclePreview(t, OID, np.zeros(0), np.zeros((0, 1, 3))), "empty"),
    "non-monotonic": (lambda t: ObstaclePreview(t, OID, [0.1, 0.1], np.array([[C], [C]])), "not increasing"),
    "future": (lambda t: ObstaclePreview(t + 0.9, OID, [0.0], np.array([[C]])), "ahead of sim time"),
    "far away": (lambda t: ObstaclePreview(t, OID, [0.0], np.array([[[1e6, 0.0, 0.0]]])), "farther than"),
    "past": (lambda t: ObstaclePreview(t - 3.0, OID, [0.0], np.array([[C]])), "in the past"),
    "id vanished": (lambda t: ObstaclePreview(t, ("obstacle_2",), [0.0], np.array([[C]])), "missing"),
}


CASES = [("force", c) for c in BAD_FORCE] + [("obstacle", c) for c in BAD_OBSTACLE]


@pytest.mark.parametrize("kind, case", CASES)
def test_bad_preview_is_refused_and_the_last_good_kept(smoother, kind, case):
    make, why = (BAD_FORCE if kind == "force" else BAD_OBSTACLE)[case]
    keep = smoother.set_force_preview if kind == "force" else smoother.set_obstacle_preview
    attr = "force_preview" if kind == "force" else "obstacle_preview"
    t = 5 * T
    last = getattr(smoother, attr)
    reason = keep(make(t), now=t)
    assert reason is not None and why in reason and "last good preview kept" in reason
    assert getattr(smoother, attr) is last
    still_working(smoother, t)


def test_a_preview_stamped_ahead_never_locks_the_on_time_ones_out(smoother):
    """A rogue preview stamped 0.9 s ahead is refused (it would otherwise be the last good one
    and every on-time preview "older"); one within the tolerance is taken, and the next on-time
    one is taken as well: no message blocks the later ones for longer than one MPC step."""
    t = 5 * T
    assert "ahead of sim time" in smoother.set_obstacle_preview(good_obstacle(t + 0.9), now=t)
    for k in range(1, 4):
        assert smoother.set_obstacle_preview(good_obstacle(t + k * T), now=t + k * T) is None
    t = 8 * T
    assert smoother.set_obstacle_preview(good_obstacle(t + 0.005), now=t) is None
    assert smoother.set_obstacle_preview(good_obstacle(t + T), now=t + T) is None


def test_preview_shorter_than_the_horizon_is_extended_and_reported(smoother):
    """A preview stamped 0.2 s before the step covers 0.2 s less than the horizon: used, its last
    value held over the rest, and said so."""
    t = 5 * T
    assert smoother.set_force_preview(good_force(t - 0.0), now=t) is None
    assert smoother.set_obstacle_preview(good_obstacle(t), now=t) is None
    smoother.pop_events()
    still_working(smoother, t + 0.2)
    ev = smoother.pop_events()
    assert sum("shorter than the horizon" in e and "extended with its last value" in e for e in ev) == 2


def test_a_preview_one_mpc_step_old_is_normal_running_and_not_reported(smoother):
    """In real time the smoother steps on its sim-time timer, up to one MPC step T after the
    preview's stamp: that is normal running (issue: a WARN every second buried real ones)."""
    t = 5 * T
    smoother.set_force_preview(good_force(t), now=t)
    smoother.set_obstacle_preview(good_obstacle(t), now=t)
    smoother.pop_events()
    still_working(smoother, t + T)
    assert not [e for e in smoother.pop_events() if "shorter than the horizon" in e]
    still_working(smoother, t + 2 * T)
    assert [e for e in smoother.pop_events() if "shorter than the horizon" in e]


def test_ids_appearing_are_reported_and_ignored(smoother):
    t = 5 * T
    p = ObstaclePreview(t, OID + ("obstacle_9",), [0.0], np.array([[C, C + 1.0]]))
    assert smoother.set_obstacle_preview(p, now=t) is None
    f = ForceLimitPreview(t, ("extra",) + FID, [0.0], [[5.0, 30.0]])
    assert smoother.set_force_preview(f, now=t) is None
    ev = smoother.pop_events()
    assert any("obstacle preview ids changed (new ['obstacle_9']" in e for e in ev)
    assert any("force bound preview ids changed (new ['extra']" in e for e in ev)
    out = smoother.step_force(t)
    assert out.ids == FID and out.values[0, 0] <= 30.0 + 1e-9     # the extra bound is not used


def test_a_step_before_the_last_one_repeats_the_last_output(smoother):
    t = 5 * T
    smoother.set_force_preview(good_force(t), now=t)
    a = smoother.step_force(t)
    b = smoother.step_force(t - 0.03)
    assert b is a and any("before the last one" in e for e in smoother.pop_events())


def _joint_trajectory(names, rows):
    msg = JointTrajectory()
    msg.joint_names = list(names)
    for j, r in enumerate(rows):
        pt = JointTrajectoryPoint(positions=list(r))
        pt.time_from_start.nanosec = j * 10_000_000
        msg.points.append(pt)
    return msg


def test_names_and_values_lengths_differ_at_the_message_level():
    with pytest.raises(MessageError, match="1 positions for 2 joint_names"):
        force_preview_from_msg(_joint_trajectory(["a", "b"], [[1.0]]))
    msg = MultiDOFJointTrajectory()
    msg.joint_names = ["obstacle_1", "obstacle_2"]
    msg.points.append(MultiDOFJointTrajectoryPoint(transforms=[Transform(translation=Vector3())]))
    with pytest.raises(MessageError, match="1 transforms for 2 joint_names"):
        obstacle_preview_from_msg(msg)
