"""The obstacles of a tick as a table (whole_body_controller.obstacle_table.ObstacleTable): the
bound evaluation's table is the message at t (eq. 16's model computed here by hand), missing and
stale obstacles held still and inflated; a table and the dict of the same obstacles give the
controller the same tick, bit for bit, on both paths; a malformed table is refused."""

from __future__ import annotations

import numpy as np
import pytest

from controller_helpers import DT, Q0, lwr, tip_pose
from smooth_constraint_control.contract.bounds import SmoothedObstacles
from whole_body_controller.bound_inputs import ERROR, BoundInputs, ObstacleState
from whole_body_controller.config import ControllerConfig
from whole_body_controller.controller import WholeBodyController
from whole_body_controller.obstacle_table import ObstacleTable

IDS = ["a", "b", "c"]
RAW = [0.05, 0.04, 0.06]


def _message(stamp, ids, rng, radii=True):
    P, n = 4, len(ids)
    times = np.array([0.0, 0.01, 0.02, 0.03])
    pos, vel, acc = (rng.normal(size=(P, n, 3)) for _ in range(3))
    r = rng.uniform(0.03, 0.08, size=(P, n)) if radii else None
    rd = rng.normal(size=(P, n)) * 0.1 if radii else None
    return SmoothedObstacles(stamp, ids, times, pos, vel, acc, r, rd)


def _by_hand(s: SmoothedObstacles, t: float, oid: str, raw: float):
    """Eq. 16 at t from the message's arrays: x_k + ẋ_k τ + ẍ_k τ²/2 + j_k τ³/6, ..., and
    the radius r_k + ṙ_k τ (never below the raw one; then its rate 0)."""
    i, tau = s.ids.index(oid), t - s.stamp
    k = int(np.searchsorted(s.times, tau, side="right") - 1)
    dt = tau - s.times[k]
    a0 = s.accelerations[k, i]
    j = (s.accelerations[k + 1, i] - a0) / (s.times[k + 1] - s.times[k])
    x = s.positions[k, i] + s.velocities[k, i] * dt + a0 * dt**2 / 2 + j * dt**3 / 6
    v = s.velocities[k, i] + a0 * dt + j * dt**2 / 2
    r, rd = s.radii[k, i] + s.radius_rates[k, i] * dt, s.radius_rates[k, i]
    return x, v, a0 + j * dt, (r, rd) if r >= raw else (raw, 0.0)


def test_the_table_is_the_message_at_t():
    rng = np.random.default_rng(4)
    b = BoundInputs(IDS, RAW, [])
    s = _message(1.0, ["c", "x", "a", "b"], rng)     # another order, an unknown id
    b.set_obstacles(s)
    for t in (1.0, 1.004, 1.017, 1.029):
        table, _, issues = b.evaluate(t)
        assert isinstance(table, ObstacleTable) and table.ids == tuple(IDS) and not issues
        for k, oid in enumerate(IDS):
            x, v, a, (r, rd) = _by_hand(s, t, oid, RAW[k])
            np.testing.assert_allclose(table.centre[k], x, rtol=0, atol=1e-12)
            np.testing.assert_allclose(table.velocity[k], v, rtol=0, atol=1e-12)
            np.testing.assert_allclose(table.acceleration[k], a, rtol=0, atol=1e-12)
            assert table.radius[k] == pytest.approx(r, abs=1e-14)
            assert table.radius_rate[k] == pytest.approx(rd, abs=1e-14)
            assert not table.stale[k] and not table[oid].stale


def test_missing_and_stale_obstacles_are_held_still_inflated():
    rng = np.random.default_rng(5)
    b = BoundInputs(IDS + ["never"], RAW + [0.05], [], timeout=0.1, stale_inflation=0.05)
    b.set_obstacles(_message(0.0, IDS, rng, radii=False))
    first, _, _ = b.evaluate(0.005)
    b.set_obstacles(_message(0.01, ["a", "c"], rng, radii=False))
    table, _, issues = b.evaluate(0.012)
    assert table.ids == ("a", "b", "c")             # "never": not constrained, left out
    messages = [i.message for i in issues if i.level == ERROR]
    assert any("'b' missing" in m and "held still" in m for m in messages)
    assert any("'never' missing" in m and "not constrained" in m for m in messages)
    held = table["b"]
    assert held.stale and not table["a"].stale and not table["c"].stale
    np.testing.assert_array_equal(held.centre, first["b"].centre)
    assert not held.velocity.any() and not held.acceleration.any()
    assert held.radius == pytest.approx(RAW[1] + 0.05) and held.radius_rate == 0.0
    fresh = b.obstacles.at(0.012)[0]
    np.testing.assert_array_equal(table.centre[[0, 2]], fresh)
    stale, _, issues = b.evaluate(0.5)              # every bound stale: all held
    assert stale.ids == ("a", "b", "c") and stale.stale.all()
    np.testing.assert_array_equal(stale.centre, table.centre)     # each one's last state
    np.testing.assert_allclose(stale.radius, np.array(RAW) + 0.05)
    assert any("stale" in i.message for i in issues)


@pytest.mark.parametrize("compiled", [True, False])
def test_a_table_and_the_dict_give_the_same_tick(compiled):
    robot = lwr()
    ids = [f"o{i}" for i in range(12)]
    cfg = ControllerConfig(task_mode="motion", obstacle_ids=ids, obstacle_radii=[0.03] * 12)
    by_dict, by_table = (WholeBodyController(robot, cfg, compiled=compiled) for _ in range(2))
    tip = tip_pose(robot, Q0).translation
    rng = np.random.default_rng(6)
    offsets = rng.normal(size=(12, 3)) * 0.15
    q, qd = Q0.copy(), np.zeros(7)
    for k in range(30):
        obstacles = {oid: ObstacleState(tip + offsets[i] + [0.0, 0.002 * k, 0.0],
                                        np.array([0.0, 2.0, 0.0]), np.zeros(3), 0.03, 0.0)
                     for i, oid in enumerate(ids)}
        if k % 3 == 1:      # a subset, in another order, with an id not configured
            obstacles = {"zz": obstacles["o0"], **{oid: obstacles[oid] for oid in ids[:5:-1]}}
        a = by_dict.tick(k * DT, q, qd, obstacles, {})
        b = by_table.tick(k * DT, q, qd, ObstacleTable.of(obstacles), {})
        assert a.fallback == b.fallback and a.fallback != "safe"
        assert a.tau.tobytes() == b.tau.tobytes(), k
        assert a.min_distance == b.min_distance
        q, qd = q + DT * qd, qd + DT * a.qdd


def test_a_malformed_table_is_refused():
    c = np.zeros((2, 3))
    with pytest.raises(ValueError, match="repeated ids"):
        ObstacleTable(["a", "a"], c, c, c, [0.1, 0.1], [0.0, 0.0])
    with pytest.raises(ValueError, match="centre has shape"):
        ObstacleTable(["a", "b"], np.zeros(3), c, c, [0.1, 0.1], [0.0, 0.0])
    with pytest.raises(ValueError, match="radius is not numbers"):
        ObstacleTable(["a", "b"], c, c, c, ["x", None], [0.0, 0.0])
    robot = lwr()
    ctrl = WholeBodyController(robot, ControllerConfig(
        task_mode="motion", obstacle_ids=["a", "b"], obstacle_radii=[0.03, 0.03]))
    table = ObstacleTable(["a", "b"], c + 5.0, c, c, [0.1, 0.1], [0.0, 0.0])
    table.centre = np.zeros(3)          # replaced after it was made: would broadcast
    res = ctrl.tick(0.0, Q0, np.zeros(7), table, {})
    assert res.fallback == "safe" and np.all(np.isfinite(res.tau))
    table.centre = c + np.nan
    res = ctrl.tick(0.001, Q0, np.zeros(7), table, {})
    assert res.fallback == "safe" and "non-finite" in res.reason
