"""constraint_smoother.preview_hold: a preview ahead of a lagging sim clock by more than
future_tolerance but at most future_hold is held (the newest per kind) and due once the clock
reaches it; farther ahead, or on time, it is not held (refused, or kept at once, as before)."""

from __future__ import annotations

import numpy as np

from constraint_smoother.preview_hold import HELD, SUPERSEDED, PreviewHold
from constraint_smoother.smoother import ConstraintSmoother
from smooth_constraint_control.contract.bounds import ObstaclePreview
from smoother_helpers import smoother_config

CFG = smoother_config(method="mpc", preview_horizon=0.3, obstacle_sides=(-1, -1, 1))   # tolerance 0.01, hold 0.1
KIND = "obstacle_preview"


def preview(stamp: float, y: float = 0.3) -> ObstaclePreview:
    c = [[0.5, y, 0.2]]
    return ObstaclePreview(stamp, ("obstacle_1",), [0.0, 0.3], [c, c])


def test_only_previews_between_the_tolerance_and_the_hold_are_held():
    assert (CFG.future_tolerance, CFG.future_hold) == (0.01, 0.1)
    hold = PreviewHold()
    assert hold.offer(CFG, KIND, preview(1.01), 1.0) is None   # within the tolerance: kept at once
    assert hold.offer(CFG, KIND, preview(0.5), 1.0) is None    # in the past: not for the hold
    assert hold.offer(CFG, KIND, preview(1.9), 1.0) is None    # 0.9 s ahead: refused as before
    assert len(hold) == 0
    assert hold.offer(CFG, KIND, preview(1.03), 1.0) == HELD and len(hold) == 1
    assert hold.offer(CFG, KIND, preview(1.1), 1.0) == HELD    # exactly future_hold ahead


def test_a_bad_preview_is_not_held_and_never_displaces_a_good_one():
    """Bad but for its time (NaN, 200 m away): not for the hold (the node refuses it at once,
    with its reason); the good one held before stays held."""
    hold = PreviewHold()
    good = preview(1.03)
    assert hold.offer(CFG, KIND, good, 1.0) == HELD
    nan = ObstaclePreview(1.05, ("obstacle_1",), [0.0, 0.3], [[[0.5, np.nan, 0.2]]] * 2)
    far = preview(1.05, y=200.0)
    assert hold.offer(CFG, KIND, nan, 1.0) is None and hold.offer(CFG, KIND, far, 1.0) is None
    assert hold.due(CFG, KIND, 1.05) is good


def test_the_newest_is_held_and_due_once_the_clock_reaches_it():
    hold = PreviewHold()
    newer, older = preview(1.05), preview(1.03)
    assert hold.offer(CFG, KIND, newer, 1.0) == HELD
    assert hold.offer(CFG, KIND, older, 1.0) == SUPERSEDED
    assert hold.due(CFG, KIND, 1.02) is None                    # 1.05 > 1.02 + 0.01
    assert hold.due(CFG, "force_limit_preview", 1.05) is None   # per kind
    assert hold.due(CFG, KIND, 1.04) is newer                   # 1.05 <= 1.04 + 0.01
    assert hold.due(CFG, KIND, 1.2) is None and len(hold) == 0  # once


def test_a_kept_preview_as_new_drops_the_held_one():
    hold = PreviewHold()
    hold.offer(CFG, KIND, preview(1.05), 1.0)
    hold.taken(KIND, 1.04)                                      # older: still held
    assert len(hold) == 1
    hold.taken(KIND, 1.05)
    assert len(hold) == 0


def test_the_due_preview_is_what_the_core_smooths_to():
    """A lagging clock: the sim's preview moving the sphere to y = 0.1 arrives 30 ms ahead of the
    node's sim time. The core alone refuses it (its news lost); held and given to the core when
    due, the smoothed centre is at or below the new raw one (obstacle side -1 along y) by then."""
    core, lost = ConstraintSmoother(CFG), ConstraintSmoother(CFG)
    for c in (core, lost):
        assert c.set_obstacle_preview(preview(0.0), now=0.0) is None
        c.step_obstacles(0.0)
    news = preview(0.08, y=0.1)
    assert "ahead of sim time" in lost.set_obstacle_preview(news, now=0.05)
    hold = PreviewHold()
    assert hold.offer(CFG, KIND, news, 0.05) == HELD
    for k in range(6, 13):
        t = round(k * CFG.mpc_step, 9)
        due = hold.due(CFG, KIND, t)
        if due is not None:
            assert t == 0.07 and core.set_obstacle_preview(due, now=t) is None
        got, old = core.step_obstacles(t), lost.step_obstacles(t)
    assert got.positions[0, 0, 1] <= 0.1 + 1e-9 < 0.3 - 1e-9 <= old.positions[0, 0, 1] + 1e-9
    assert np.all(np.isfinite(got.positions))
