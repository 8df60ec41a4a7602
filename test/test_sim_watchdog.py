"""Watchdog and lockstep matching (no ROS): the safe hold engages after the timeout, stops a
moving arm and keeps it still (drift bounded), and releases when valid commands come back."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from sim_bridge.watchdog import Match, Watchdog, classify_stamp
from sim_bridge.world import SimWorld, WorldSettings
from smooth_constraint_control.contract.scenario_file import load_scenario


def test_classify_stamp():
    t_k = 3_800_000_000
    assert classify_stamp(None, t_k) is Match.CURRENT
    assert classify_stamp(3.8, t_k) is Match.CURRENT
    assert classify_stamp(3.799, t_k) is Match.STALE
    assert classify_stamp(3.801, t_k) is Match.UNEXPECTED


def test_watchdog_timing():
    wd = Watchdog(0.05, now=0.0)
    assert not wd.check(0.05) and wd.check(0.0501) and wd.engagements == 1
    assert wd.check(1.0) and wd.engagements == 1  # stays engaged, counted once
    assert wd.feed(1.2) and not wd.engaged and wd.releases == 1
    assert not wd.feed(1.21)
    with pytest.raises(ValueError):
        Watchdog(0.0)


def test_safe_hold_stops_the_arm_and_releases(lwr):
    """A PD loop swings joints 1 and 4; the commands stop at 0.3 s. The last command is reused
    until the timeout (50 ms of sim time), then the hold τ = g(q) − D_h M q̇ engages: the arm comes
    to rest (|q̇| < 1e-3 rad/s) and stays put, drifting less than the distance its speed allows;
    commands come back at 1.2 s and release the hold."""
    s = load_scenario("e2_obstacle.yaml", lwr)
    w = SimWorld(s, lwr, WorldSettings(hold_damping=20.0))
    m, d = lwr.model, lwr.model.createData()
    wd = Watchdog(0.05, now=0.0)

    def pd(t, q, qd):
        q_ref = s.q0 + np.r_[0.3 * np.sin(4 * t), 0, 0, 0.3 * np.sin(4 * t), 0, 0, 0]
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        return pin.computeGeneralizedGravity(m, d, q) + M @ (100 * (q_ref - q) - 20 * qd)

    latest, engaged_at, q_engage, speed_engage = None, None, None, None
    after = []
    while w.t < 2.0:
        t = w.t
        if t < 0.3 or t >= 1.2:  # valid commands arrive
            latest = pd(t, w.q, w.qd)
            if wd.feed(t):
                assert t == pytest.approx(1.2, abs=1e-9) and np.abs(w.qd).max() < 1e-3
        engaged = wd.check(t)
        if engaged and engaged_at is None:
            engaged_at, q_engage, speed_engage = t, w.q, np.abs(w.qd).max()
        if engaged_at is not None and 0.8 <= t < 1.2:
            after.append((w.q, np.abs(w.qd).max()))
        used = w.step(None if engaged else latest)
        assert used is (not engaged)
        if not engaged:
            assert w.applied_effort == pytest.approx(np.clip(latest, -lwr.limits.tau_max,
                                                             lwr.limits.tau_max))
    assert engaged_at == pytest.approx(0.3 + 0.05, abs=1.5e-3)  # after the timeout, not before
    assert speed_engage > 0.1  # the arm was really moving when the hold engaged
    qs = np.array([a[0] for a in after])
    assert max(a[1] for a in after) < 1e-3
    assert np.abs(qs - q_engage).max() < 2 * speed_engage / 20.0  # ≈ v0 / D_h, bounded
    assert np.ptp(qs, axis=0).max() < 1e-4  # and it stays there
    assert wd.engagements == 1 and wd.releases == 1 and not wd.engaged
    assert w.hold_steps == pytest.approx(850, abs=2)  # 0.35 s … 1.2 s


def test_a_command_ages_on_held_steps_too():
    """command_reuse_steps counts steps, whatever drove them: a valid command followed by steps
    held for rejected commands is not applied again once it is older than the limit, and a new
    one always is (sim_loop asks every step)."""
    from sim_bridge.command_intake import CommandIntake
    intake = CommandIntake(np.ones(7), np.ones(7), reuse_steps=3)
    assert intake.reuse(True, True)                       # a new command, applied
    for _ in range(5):                                    # held: a rejected command each step
        intake.reuse(False, False)
    assert not intake.reuse(False, True) and intake.expired == 1 and intake.reused == 0
    assert intake.reuse(True, True) and intake.age == 0
    assert [intake.reuse(False, True) for _ in range(4)] == [True, True, True, False]
    assert (intake.reused, intake.expired) == (3, 2)
