"""Metrics against hand-computed values on synthetic series."""

from __future__ import annotations

import numpy as np
import pytest

from smooth_constraint_control.study import metrics


def test_torque_rate_is_first_difference_over_dt_in_window():
    dt = 1e-3
    t = np.arange(0, 2.0 + dt / 2, dt)
    tau = np.zeros((t.size, 2))
    tau[t >= 0.5, 0] = 100.0          # step before the window: not counted
    tau[t >= 1.5, 1] = -3.0           # step of 3 N m in one tick inside the window: 3000 N m/s
    tau[:, 0] += 2.0 * np.sin(t)      # smooth part: |rate| <= 2
    m = metrics.torque_metrics(t, tau, dt, t_start=1.0)
    assert m["max_abs_tau_dot_per_joint"][1] == pytest.approx(3000.0)
    assert m["max_abs_tau_dot_per_joint"][0] == pytest.approx(2.0 * np.cos(1.0), rel=1e-3)
    assert m["max_abs_tau_dot"] == pytest.approx(3000.0)
    assert m["max_abs_tau"] == pytest.approx(102.0, rel=1e-6)  # 100 + 2 sin(t), peak at pi/2


def test_window_and_series_metrics():
    t = np.linspace(0, 3, 301)
    d = np.where(t < 0.5, -1.0, 0.2 - 0.01 * t)
    assert metrics.min_over_window(t, d) == pytest.approx(0.2 - 0.03)
    f = np.full_like(t, 20.0)
    fmax = np.where(t < 2.0, 50.0, 12.0)
    assert metrics.max_excess(t, f, fmax) == pytest.approx(8.0)
    e = np.tile([3.0, 4.0], (t.size, 1))
    assert metrics.rms(t, e) == pytest.approx(5.0)


def test_timing_stats_and_errors():
    s = metrics.TimingStats.of(np.arange(1, 101, dtype=float))
    assert s.median == pytest.approx(50.5) and s.max == 100 and s.count == 100
    assert s.p99 == pytest.approx(np.percentile(np.arange(1, 101), 99))
    with pytest.raises(ValueError, match="no sample"):
        metrics.torque_metrics([0.0, 0.1], np.zeros((2, 1)), 0.1, t_start=1.0)
    with pytest.raises(ValueError, match=r"\(K, n\)"):
        metrics.torque_metrics([0.0, 0.1], np.zeros(2), 0.1)


def test_robot_obstacle_distance_equals_pinocchio_computedistances():
    """The metric's robot–sphere distance (direct coal calls) equals Pinocchio's collision
    pipeline on a geometry model with the sphere added (computeDistances), on random states."""
    import coal
    import pinocchio as pin

    from smooth_constraint_control.models.obstacle_distance import RobotObstacleDistance
    from smooth_constraint_control.models.robot_model import load_robot_model

    robot = load_robot_model()
    metric = RobotObstacleDistance(robot)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, robot.nv)
        c, r = rng.uniform(-0.6, 0.6, 3) + [0.0, 0.0, 0.4], float(rng.uniform(0.02, 0.15))
        gm = robot.collision_model.copy()
        n = gm.ngeoms
        sid = gm.addGeometryObject(pin.GeometryObject("sphere", 0, pin.SE3(np.eye(3), c), coal.Sphere(r)))
        for k in range(n):
            gm.addCollisionPair(pin.CollisionPair(k, sid))
        gd = gm.createData()
        d = robot.model.createData()
        pin.updateGeometryPlacements(robot.model, d, gm, gd, q)
        pin.computeDistances(gm, gd)
        expected = min(res.min_distance for res in gd.distanceResults)
        assert metric.closest(q, c[None], [r]) == pytest.approx(expected, abs=1e-9)
