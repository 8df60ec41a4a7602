"""Never less conservative, at every 1 ms instant: seeded random schedules (piecewise constant,
jumps up and down at random times -- off the 10 ms grid, on it, and two inside one interval),
1-D force limits and 3-D obstacles with the robot on random sides, through the smoother in
lockstep; every output evaluated with bounds.py ``at`` at every 1 ms instant, as the controller
does, against the raw schedule (constraint_smoother.conservativeness).

1 000 schedules on a short horizon (N_T = 0.3 s, runs of 1 s) for ``mpc``, ``mpc_dynamic`` and the
sphere formulation, a few at the paper's N_T = 1.5 s; the alternatives' violations are measured
by the same checker and reported, not asserted."""

from __future__ import annotations

import numpy as np
import pytest

from constraint_smoother.conservativeness import force_violations, obstacle_overshoot, obstacle_violations
from constraint_smoother.smoother import ConstraintSmoother, run_force, run_obstacles
from smoother_helpers import smoother_config
T = 0.01
RADIUS = 0.05
SEED = 2015


def jump_times(rng, t_end: float) -> np.ndarray:
    """0, then 1-4 jumps in (0, t_end): uniform (off the grid), some snapped onto the grid, and
    sometimes a second jump less than one MPC step after another."""
    k = rng.integers(1, 5)
    t = rng.uniform(0.02, t_end - 0.02, k)
    snap = rng.random(k) < 0.2
    t[snap] = np.round(t[snap] / T) * T
    if rng.random() < 0.3:
        t = np.append(t, t[0] + rng.uniform(0.0005, 0.0095))
    t = np.unique(np.round(t, 9))
    return np.concatenate([[0.0], t[(t > 0) & (t < t_end)]])


def force_schedule(rng, t_end):
    st = jump_times(rng, t_end)
    sv = rng.uniform(0.0, 60.0, len(st))
    sv[rng.random(len(st)) < 0.1] = 0.0
    return st, sv[:, None]


def obstacle_schedule(rng, t_end):
    st = jump_times(rng, t_end)
    c = [rng.uniform(-0.5, 0.5, 3)]
    for _ in st[1:]:
        step = rng.uniform(-0.4, 0.4, 3) * (rng.random(3) < 0.7)
        c.append(c[-1] + step)
    sides = rng.choice([-1.0, 1.0], 3)
    return st, np.array(c)[:, None, :], sides


def run_force_schedules(method, n, horizon, t_end, seed):
    rng = np.random.default_rng(seed)
    bad = []
    for i in range(n):
        st, sv = force_schedule(rng, t_end)
        s = ConstraintSmoother(smoother_config(method=method, preview_horizon=horizon))
        out = run_force(s, ("contact_normal",), st, sv, t_end)
        v = force_violations(st, sv[:, 0], out, t_end)
        if v:
            bad.append((i, v, st.tolist(), sv[:, 0].tolist()))
    return bad


def run_obstacle_schedules(method, formulation, n, horizon, t_end, seed):
    rng = np.random.default_rng(seed)
    bad = []
    for i in range(n):
        st, sc, sides = obstacle_schedule(rng, t_end)
        cfg = smoother_config(method=method, preview_horizon=horizon, obstacle_formulation=formulation,
                             obstacle_sides=tuple(sides), obstacle_radii=(RADIUS,))
        s = ConstraintSmoother(cfg)
        out = run_obstacles(s, ("obstacle_1",), st, sc, t_end)
        if formulation == "sphere":
            v = obstacle_violations(st, sc[:, 0], out, t_end, radius=RADIUS)
        else:
            v = obstacle_violations(st, sc[:, 0], out, t_end, sides=sides)
        if v:
            bad.append((i, v, st.tolist(), sides.tolist()))
    return bad


# 350 + 250 + 250 + 150 = 1 000 schedules on the short horizon
SHORT = [("force", "mpc", None, 350), ("obstacle", "mpc", "per_axis", 250),
         ("obstacle", "mpc_dynamic", "per_axis", 250), ("obstacle", "mpc_dynamic", "sphere", 100),
         ("obstacle", "mpc", "sphere", 50)]


@pytest.mark.parametrize("kind, method, formulation, n", SHORT)
def test_no_instant_less_conservative_short_horizon(kind, method, formulation, n):
    seed = SEED + 100 * SHORT.index((kind, method, formulation, n))
    if kind == "force":
        bad = run_force_schedules(method, n, 0.3, 1.0, seed)
    else:
        bad = run_obstacle_schedules(method, formulation, n, 0.3, 1.0, seed)
    assert bad == [], f"{len(bad)} of {n} schedules with violating instants (first: {bad[:2]})"


def test_force_mpc_dynamic_is_eq14_like_mpc():
    """For force limits both methods are eq. 14 (eq. 20-21 are the obstacle's): same outputs, so
    the force schedules above cover mpc_dynamic too."""
    rng = np.random.default_rng(SEED)
    for _ in range(5):
        st, sv = force_schedule(rng, 1.0)
        a, b = (run_force(ConstraintSmoother(smoother_config(method=m, preview_horizon=0.3)), ("contact_normal",),
                          st, sv, 1.0) for m in ("mpc", "mpc_dynamic"))
        assert all(np.array_equal(x.values, y.values) for x, y in zip(a, b))


@pytest.mark.parametrize("kind, method, formulation, n", [
    ("force", "mpc", None, 4), ("obstacle", "mpc", "per_axis", 3),
    ("obstacle", "mpc_dynamic", "per_axis", 3), ("obstacle", "mpc_dynamic", "sphere", 2)])
def test_no_instant_less_conservative_paper_horizon(kind, method, formulation, n):
    """The paper's N_T = 1.5 s (N = 150), runs of 2.5 s."""
    seed = SEED + 7
    if kind == "force":
        bad = run_force_schedules(method, n, 1.5, 2.5, seed)
    else:
        bad = run_obstacle_schedules(method, formulation, n, 1.5, 2.5, seed)
    assert bad == []


def test_alternatives_violations_are_measured(record_property):
    """The baseline and the alternatives through the same checker on 40 + 40 of the schedules:
    measured and reported (``-s`` prints the table), not asserted to be zero."""
    rows = []
    for method in ("none", "linear_ramp", "quintic", "ruckig", "lowpass"):
        fb = run_force_schedules(method, 40, 0.3, 1.0, SEED + 1)
        ob = run_obstacle_schedules(method, "per_axis", 40, 0.3, 1.0, SEED + 2)
        row = (method, len(fb), sum(b[1] for b in fb), len(ob), sum(b[1] for b in ob))
        rows.append(row)
        record_property(f"violations_{method}", row[1:])
        assert all(isinstance(v, int) and v >= 0 for v in row[1:])
    print("\nmethod       | force: schedules / instants violated (of 40) | obstacle: schedules / instants (of 40)")
    for m, fs, fi, os_, oi in rows:
        print(f"{m:12s} | {fs:3d} / {fi:6d} | {os_:3d} / {oi:6d}")


def run_overshoot(cap: bool, n: int, horizon: float, t_end: float, seed: int, method="mpc"):
    """Largest overshoot (conservativeness.obstacle_overshoot) over n random schedules."""
    rng = np.random.default_rng(seed)
    worst = -np.inf
    for _ in range(n):
        st, sc, sides = obstacle_schedule(rng, t_end)
        cfg = smoother_config(method=method, preview_horizon=horizon, obstacle_sides=tuple(sides),
                             obstacle_radii=(RADIUS,), overshoot_cap=cap)
        out = run_obstacles(ConstraintSmoother(cfg), ("obstacle_1",), st, sc, t_end)
        worst = max(worst, obstacle_overshoot(st, sc[:, 0], out, t_end, sides, horizon))
    return worst


@pytest.mark.parametrize("method", ["mpc", "mpc_dynamic"])
def test_overshoot_cap_keeps_the_centre_within_the_previewed_reach(method):
    """With the cap the smoothed centre never goes past the most robot-side raw value its preview
    has shown (at any 1 ms instant, 60 random schedules); eq. 19 alone does, by millimetres to
    centimetres, on the same schedules (so this check can fail)."""
    capped = run_overshoot(True, 60, 0.3, 1.0, SEED + 11, method)
    paper = run_overshoot(False, 60, 0.3, 1.0, SEED + 11, method)
    assert capped <= 1e-9, capped
    assert paper > 1e-3, paper


def test_overshoot_cap_one_jump_toward_the_robot():
    """E2's shape: the centre jumps 0.35 m toward the robot (side -1 along y) at 0.8 s, away at
    1.6 s. Capped: it settles on the new position without passing it, stays on it while the
    raw one is there, and the robot side of every axis that never moves is the raw value itself
    (x̄ = c there); so for robot points beyond the jump, the smoothed sphere is the closer one."""
    st = np.array([0.0, 0.8, 1.6])
    c = np.array([[0.5, 0.40, 0.3], [0.5, 0.05, 0.3], [0.5, 0.40, 0.3]])[:, None, :]
    sides = (-1.0, -1.0, 1.0)
    cfg = smoother_config(method="mpc", preview_horizon=0.5, obstacle_sides=sides, obstacle_radii=(RADIUS,))
    out = run_obstacles(ConstraintSmoother(cfg), ("obstacle_1",), st, c, 2.5)
    t = np.round(np.arange(0.0, 2.49, 1e-3), 9)
    xs = np.array([out[min(int(ti / 0.01 + 1e-9), len(out) - 1)].at(ti)[0][0] for ti in t])
    raw = c[np.maximum(np.searchsorted(st, t, side="right") - 1, 0), 0]
    assert np.all(xs[:, 1] >= 0.05 - 1e-9)                       # never past the jump's reach
    assert np.all(-xs[:, 1] >= -raw[:, 1] - 1e-9)                 # never less conservative
    np.testing.assert_allclose(xs[:, [0, 2]], raw[:, [0, 2]], atol=1e-12)   # still axes: x̄ = c
    on = (t >= 0.8) & (t < 1.6)
    np.testing.assert_allclose(xs[on, 1], 0.05, atol=1e-9)
    rng = np.random.default_rng(SEED)
    p = np.column_stack([rng.uniform(-1, 1, len(t)), rng.uniform(-1, 0.05, len(t)),
                         rng.uniform(-1, 1, len(t))])           # robot side of the jump's reach
    assert np.all(np.linalg.norm(p - xs, axis=1) <= np.linalg.norm(p - raw, axis=1) + 1e-12)
    assert obstacle_overshoot(st, c[:, 0], out, 2.5, sides, 0.5) <= 1e-9
