"""Contract messages <-> core values: round trips, evaluation between samples, clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from smooth_constraint_control.contract import bound_msgs as bm
from smooth_constraint_control.contract.bounds import (ForceLimitPreview, ObstaclePreview,
                                              SmoothedForceLimits, SmoothedObstacles)


def test_force_preview_round_trip_and_zero_order_hold():
    p = ForceLimitPreview(4.99, ["f1", "f2"], [0.0, 0.013, 1.0], [[50, 5], [12, 6], [16, 7]])
    q = bm.force_preview_from_msg(bm.force_preview_to_msg(p))
    assert q.ids == p.ids and np.array_equal(q.values, p.values)
    assert q.times == pytest.approx(p.times, abs=1e-9) and q.stamp == pytest.approx(4.99, abs=1e-9)
    assert list(q.at(4.99 + 0.012)) == [50, 5] and list(q.at(4.99 + 0.0131)) == [12, 6]
    assert list(q.at(100.0)) == [16, 7]  # the last point holds to the end


def test_obstacle_preview_round_trip():
    pos = np.arange(12.0).reshape(2, 2, 3)
    p = ObstaclePreview(1.0, ["a", "b"], [0.0, 0.5], pos)
    q = bm.obstacle_preview_from_msg(bm.obstacle_preview_to_msg(p))
    assert np.array_equal(q.positions, pos) and q.ids == ("a", "b")


def test_smoothed_obstacle_evaluates_the_triple_integrator_between_samples():
    T, jerk = 0.01, np.array([3.0, -2.0, 1.0])
    p0, v0, a0 = np.array([0.5, 0.1, 0.9]), np.array([0.2, 0.0, -0.1]), np.array([1.0, 2.0, 0.0])
    a1 = a0 + jerk * T
    v1 = v0 + a0 * T + jerk * T**2 / 2
    x1 = p0 + v0 * T + a0 * T**2 / 2 + jerk * T**3 / 6
    s = SmoothedObstacles(2.0, ["o"], [0.0, T], [[p0], [x1]], [[v0], [v1]], [[a0], [a1]],
                          radii=[[0.1], [0.1]], radius_rates=[[0.0], [0.0]])
    s = bm.smoothed_obstacles_from_msg(bm.smoothed_obstacles_to_msg(s), bm.smoothed_radii_to_msg(s))
    for tau in np.linspace(0, T, 11):
        pos, vel, acc = s.at(2.0 + tau)
        assert pos[0] == pytest.approx(p0 + v0 * tau + a0 * tau**2 / 2 + jerk * tau**3 / 6, abs=1e-12)
        assert vel[0] == pytest.approx(v0 + a0 * tau + jerk * tau**2 / 2, abs=1e-12)
        assert acc[0] == pytest.approx(a0 + jerk * tau, abs=1e-9)
    assert s.at(2.0 + T)[0][0] == pytest.approx(x1, abs=1e-12)


def test_smoothed_obstacle_evaluation_is_the_models_sums_in_their_order_and_read_only():
    """At random times on random plans (one point, several, past the last): bit for bit the
    eq. 16 model written term by term (x_k + ẋ_k τ + ẍ_k τ²/2 + j_k τ³/6, ...); a second call at
    the same t gives the same arrays, which cannot be written."""
    rng = np.random.default_rng(7)
    for _ in range(100):
        P, n = int(rng.integers(1, 30)), int(rng.integers(1, 4))
        times = np.cumsum(np.r_[0.0, rng.uniform(0.001, 0.02, P - 1)])
        x, v, a = (rng.normal(size=(P, n, 3)) * s for s in (1.0, 1.0, 100.0))
        s = SmoothedObstacles(rng.uniform(0, 10), [f"o{i}" for i in range(n)], times, x, v, a)
        for t in s.stamp + rng.uniform(-0.01, times[-1] + 0.05, 10):
            k = max(int(np.searchsorted(times, t - s.stamp + 0.5e-9, side="right")) - 1, 0)
            tau = (t - s.stamp) - times[k]
            j = (a[k + 1] - a[k]) / (times[k + 1] - times[k]) if k + 1 < P else np.zeros((n, 3))
            want = (x[k] + v[k] * tau + a[k] * tau**2 / 2 + j * tau**3 / 6,
                    v[k] + a[k] * tau + j * tau**2 / 2, a[k] + j * tau)
            got = s.at(t)
            for g, w in zip(got, want):
                np.testing.assert_array_equal(g, w)
                with pytest.raises(ValueError):
                    g[0, 0] = 1.0
            assert s.at(t) is got


def test_a_stamp_as_sent_is_the_time_message_round_trip_bit_for_bit():
    """stamp_as_sent (the in-process loop's clock and the values' stamps) equals
    time_from_msg(time_to_msg(t)) on random times, near nanosecond ties and negative ones."""
    rng = np.random.default_rng(3)
    ts = np.r_[rng.uniform(-5, 5, 5000), rng.uniform(0, 1e6, 5000), np.arange(0, 5, 0.001),
               np.arange(10) * 1e-9 + 0.5e-9, [0.0, -0.0, 2147483647.4]]
    for t in map(float, ts):
        assert bm.stamp_as_sent(t) == bm.time_from_msg(bm.time_to_msg(t)), t


def test_smoothed_force_first_order_model():
    s = SmoothedForceLimits(5.0, ["f"], [0.0, 0.01], [[20.0], [19.0]], [[-100.0], [-50.0]])
    s = bm.smoothed_force_from_msg(bm.smoothed_force_to_msg(s))
    assert s.at(5.004)[0][0] == pytest.approx(20.0 - 0.4)
    assert s.at(5.013)[0][0] == pytest.approx(19.0 - 0.15)


@pytest.mark.parametrize("mutate, message", [
    (lambda m: m.points.clear(), "no points"),
    (lambda m: m.joint_names.clear(), "has 2 positions for 0 joint_names"),
    (lambda m: m.joint_names.append("f3"), "has 2 positions for 3 joint_names"),
    (lambda m: m.points[1].positions.__setitem__(0, float("nan")), "NaN"),
    (lambda m: setattr(m.points[1], "time_from_start", bm.duration_to_msg(0.0)), "strictly increasing"),
    (lambda m: m.joint_names.__setitem__(1, "f1"), "duplicate"),
])
def test_bad_force_preview_is_a_clear_error(mutate, message):
    msg = bm.force_preview_to_msg(ForceLimitPreview(0.0, ["f1", "f2"], [0, 1], [[1, 2], [3, 4]]))
    mutate(msg)
    with pytest.raises(bm.MessageError, match=message):
        bm.force_preview_from_msg(msg)


def test_no_ids_is_valid_nothing_to_constrain():
    p = bm.obstacle_preview_from_msg(bm.obstacle_preview_to_msg(
        ObstaclePreview(1.0, [], [0.0], np.zeros((1, 0, 3)))))
    assert p.ids == () and p.at(1.5).shape == (0, 3)


def test_time_conversion_is_exact_on_the_millisecond_grid():
    for k in (0, 1, 999, 1000, 3800, 123456):
        t = k * 1e-3
        assert bm.time_to_msg(t) == bm.time_to_msg(bm.time_from_msg(bm.time_to_msg(t)))
        assert bm.time_to_msg(t).nanosec == (k % 1000) * 1_000_000


def test_command_carries_the_state_stamp():
    from smooth_constraint_control.contract.command_msgs import command_from_msg, command_to_msg
    tau = np.array([1.0, -2.0, 3.5])
    back, stamp = command_from_msg(command_to_msg(tau, 3.801), 3)
    assert np.array_equal(back, tau) and bm.time_to_msg(stamp) == bm.time_to_msg(3.801)
    plain = command_to_msg(tau, None)
    assert command_from_msg(plain, 3)[1] is None
    with pytest.raises(bm.MessageError, match="2 values for 3 joints"):
        command_from_msg(command_to_msg(tau[:2], 1.0), 3)
    bad = command_to_msg(tau, 1.0)
    bad.data[1] = float("inf")
    with pytest.raises(bm.MessageError, match="NaN or inf"):
        command_from_msg(bad, 3)


def test_a_jump_is_in_force_at_its_exact_instant_despite_rounding():
    stamp = 3.79
    p = ForceLimitPreview(stamp, ["f"], [0.0, 3.8 - stamp], [[50.0], [12.0]])
    assert p.at(3.8)[0] == 12.0
    assert p.at(3.8 - 1e-6)[0] == 50.0


def _same(a, b):
    """Equal bit for bit: stamps, ids, every array (None where the other is None)."""
    assert type(a) is type(b)
    for name in a.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        if name == "extra":
            continue
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            assert x is not None and y is not None, name
            assert x.dtype == y.dtype and x.shape == y.shape, name
            assert np.array_equal(x.view(np.int64), y.view(np.int64)), name   # bitwise
        else:
            assert x == y, name


@pytest.mark.parametrize("seed", range(5))
def test_as_received_equals_the_message_round_trip_bit_for_bit(seed):
    """bound_msgs.as_received (the in-process loop's transport) is from_msg(to_msg(v)), bit for
    bit, for every value that crosses a topic -- times off the nanosecond grid included."""
    rng = np.random.default_rng(seed)
    P, K = 151, 7
    times = np.r_[0.0, np.cumsum(rng.uniform(1e-4, 0.02, P - 1))] + rng.uniform(0, 1e-10)
    times[0] = 0.0
    stamp = 12.3456789 + rng.uniform(0, 1e-9)
    ids = ("obstacle_1", "obstacle_2")
    so = SmoothedObstacles(stamp, ids, times, rng.normal(size=(P, 2, 3)), rng.normal(size=(P, 2, 3)),
                           rng.normal(size=(P, 2, 3)), 0.05 + rng.random((P, 2)), rng.normal(size=(P, 2)))
    _same(bm.as_received(so), bm.smoothed_obstacles_from_msg(bm.smoothed_obstacles_to_msg(so)))
    _same(bm.radii_as_received(so), bm.smoothed_force_from_msg(bm.smoothed_radii_to_msg(so)))
    sf = SmoothedForceLimits(stamp, ("contact_normal",), times, rng.random((P, 1)) * 50,
                             rng.normal(size=(P, 1)))
    _same(bm.as_received(sf), bm.smoothed_force_from_msg(bm.smoothed_force_to_msg(sf)))
    pt = np.r_[0.0, np.sort(rng.uniform(0, 1.5, K - 1))]
    fp = ForceLimitPreview(stamp, ("contact_normal",), pt, rng.random((K, 1)) * 50)
    _same(bm.as_received(fp), bm.force_preview_from_msg(bm.force_preview_to_msg(fp)))
    op = ObstaclePreview(stamp, ids, pt, rng.normal(size=(K, 2, 3)))
    _same(bm.as_received(op), bm.obstacle_preview_from_msg(bm.obstacle_preview_to_msg(op)))
    no_radii = SmoothedObstacles(stamp, ids, times, so.positions, so.velocities, so.accelerations)
    assert bm.radii_as_received(no_radii) is None


def test_as_received_refuses_what_from_msg_refuses():
    bad = ForceLimitPreview(0.0, ("contact_normal",), [0.0, 0.1], [[50.0], [np.nan]])
    with pytest.raises(bm.MessageError, match="NaN"):
        bm.as_received(bad)
    with pytest.raises(bm.MessageError, match="NaN"):
        bm.force_preview_from_msg(bm.force_preview_to_msg(bad))
    # two breakpoints within half a nanosecond: one instant after the rounding, both refuse
    close = ForceLimitPreview(0.0, ("contact_normal",), [0.0, 0.1, 0.1 + 2e-10], [[50.0], [40.0], [30.0]])
    with pytest.raises(bm.MessageError, match="strictly increasing"):
        bm.as_received(close)
    with pytest.raises(bm.MessageError, match="strictly increasing"):
        bm.force_preview_from_msg(bm.force_preview_to_msg(close))
