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


def test_obstacle_gap_is_centre_offset_plus_radius_growth():
    real = np.array([[[0.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]]])
    smooth = np.array([[[0.0, 0.0, 0.0]], [[0.7, 0.4, 0.0]], [[1.0, 0.0, 0.0]]])
    gap = metrics.obstacle_gap(real, smooth, [0.05], [[0.05], [0.05], [0.08]])
    assert gap[:, 0] == pytest.approx([0.0, 0.5, 0.03])   # |(-0.3, 0.4, 0)| = 0.5


def test_bound_gap_mean_and_max_over_the_window_without_the_unset_samples():
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 2.5])
    gap = np.array([[9.0, 0.0], [9.0, 9.0], [np.nan, np.nan], [1.0, 2.0], [0.0, 0.0], [4.0, 3.0]])
    out = metrics.bound_gap(t, gap, t_start=1.0)     # per instant the worst bound: 2, 0, 4
    assert out == {"mean": pytest.approx(2.0), "max": pytest.approx(4.0)}
    assert metrics.bound_gap(t, np.full(6, np.nan)) == {"mean": None, "max": None}


def test_gravity_torques_and_tau_minus_g():
    """g(q) of the recorded poses equals the inverse dynamics at rest (RNEA with q̇ = q̈ = 0, an
    independent computation), is (nearly) zero for the arm straight up (every link's centre
    of mass on the vertical through the base, to < 1 mm in the URDF), and max |τ − g| counts only what is beyond gravity."""
    import pinocchio as pin
    from smooth_constraint_control.models.robot_model import load_robot_model
    from smooth_constraint_control.study import analysis
    from smooth_constraint_control.study.series import ControllerLog, RunSeries
    from smooth_constraint_control.system.run_config import node_parameters, scenario_for_run

    robot = load_robot_model()
    rng = np.random.default_rng(3)
    K = 6
    q = np.array([robot.random_configuration(rng, margin=0.1) for _ in range(K)])
    q[0] = 0.0                                            # straight up
    log = ControllerLog(np.arange(K) * 0.5, np.zeros(K), np.zeros(K), [""] * K, [""] * K,
                        np.zeros(K), np.zeros(K), np.zeros(K), np.zeros(K, bool), True)
    z = np.zeros((K, 7))
    s = RunSeries("in-process", "synthetic", 1e-3, np.arange(K) * 0.5, z, q, z, np.zeros((K, 3)),
                  (), np.zeros((K, 0)), np.zeros((K, 0)), (), np.zeros((K, 0, 3)),
                  np.zeros((K, 0, 3)), np.zeros((K, 0)), log)
    params = node_parameters(scenario_for_run("e2_onto_tool.yaml"))
    g = analysis.gravity_torques(s, params)
    data = robot.model.createData()
    for k in range(K):
        ref = pin.rnea(robot.model, data, q[k], np.zeros(7), np.zeros(7))
        assert g[k] == pytest.approx(ref, abs=1e-9)
    assert np.abs(g[0]).max() < 1e-3 and np.abs(g[1:]).max() > 1.0   # CoMs < 1 mm off-axis
    s.tau = g + np.array([0, 0, 0, 2.5, 0, 0, 0])        # 2.5 N m on joint 4 beyond gravity
    s.tau[4, 1] -= 7.0                                     # and -7 N m on joint 2 at t = 2 s
    m = analysis.run_metrics(s, params, None, np.zeros((K, 3)), gravity=g)
    assert m["max_abs_tau_minus_g"] == pytest.approx(7.0)
    assert m["max_abs_tau_minus_g_per_joint"] == pytest.approx([0, 7.0, 0, 2.5, 0, 0, 0], abs=1e-9)
    assert m["max_abs_tau"] == pytest.approx(np.abs(s.tau[2:]).max())
