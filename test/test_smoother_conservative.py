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

from constraint_smoother.conservativeness import force_violations, obstacle_violations
from constraint_smoother.smoother import ConstraintSmoother, SmootherConfig, run_force, run_obstacles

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
        s = ConstraintSmoother(SmootherConfig(method=method, horizon=horizon))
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
        cfg = SmootherConfig(method=method, horizon=horizon, obstacle_formulation=formulation,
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
        a, b = (run_force(ConstraintSmoother(SmootherConfig(method=m, horizon=0.3)), ("contact_normal",),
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
