"""Which previews the smoother accepts (DESIGN.md "Topic contract"; docs/smoother.md "Bad input").

A preview is refused, with the reason, and the last good one kept, when it is empty, longer than
``max_preview_points``, holds NaN/inf, has times that do not increase from 0, a force limit that
is negative or above ``max_force_limit``, an obstacle farther than ``max_obstacle_distance`` from
the robot's base, misses a configured id, or, against sim time ``now``:

- is stamped later than ``now + future_tolerance``: a preview stamped ahead would otherwise
  become the last good one and lock every on-time preview out as "older" until sim time reached
  it, so acceptance never lets one message block later on-time ones for longer than the
  tolerance (one MPC step by default: in lockstep /clock and the preview of a step can arrive in
  either order);
- is stamped earlier than ``now - N_T`` (it covers nothing of now);
- is older than the last good preview.
"""

from __future__ import annotations

import numpy as np

from .config import SmootherConfig


def _common(cfg: SmootherConfig, stamp, times, values, now, last) -> str | None:
    if len(times) == 0:
        return "empty preview"
    if len(times) > cfg.max_preview_points:
        return f"{len(times)} points, more than max_preview_points = {cfg.max_preview_points}"
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values)) and np.isfinite(stamp)):
        return "NaN or inf"
    if np.any(np.diff(times) <= 0) or times[0] < 0:
        return "time_from_start not increasing from >= 0"
    if now is not None:
        if stamp > now + cfg.future_tolerance + 1e-9:
            return (f"stamp {stamp:.3f} s is ahead of sim time {now:.3f} s by more than "
                    f"future_tolerance = {cfg.future_tolerance:g} s")
        if stamp < now - cfg.preview_horizon:
            return f"stamp {stamp:.3f} s is in the past: it covers nothing of now ({now:.3f} s)"
    if last is not None and stamp < last.stamp - 1e-9:
        return f"stamp {stamp:.3f} s is older than the last good preview's ({last.stamp:.3f} s)"
    return None


def _ids(what: str, wanted, ids) -> str | None:
    missing = [i for i in wanted if i not in ids]
    if missing:
        return f"{what} ids {missing} missing from the preview (ids {list(ids)})"
    return None


def force_preview_problem(cfg: SmootherConfig, p, now, last) -> str | None:
    """Why the force-limit preview ``p`` is refused, or None."""
    why = _common(cfg, p.stamp, p.times, p.values, now, last)
    if why is None and np.any(p.values < 0):
        why = "negative force limit"
    if why is None and np.any(p.values > cfg.max_force_limit):
        j, i = np.unravel_index(int(np.argmax(p.values)), p.values.shape)
        why = (f"{p.ids[i]} = {p.values[j, i]:.3g} N above max_force_limit = "
               f"{cfg.max_force_limit:g} N")
    return why or _ids("force bound", cfg.force_bound_ids, p.ids)


def obstacle_preview_problem(cfg: SmootherConfig, p, now, last) -> str | None:
    """Why the obstacle preview ``p`` is refused, or None."""
    why = _common(cfg, p.stamp, p.times, p.positions, now, last)
    if why is None and p.positions.size:
        far = np.linalg.norm(p.positions, axis=-1)
        if np.any(far > cfg.max_obstacle_distance):
            j, i = np.unravel_index(int(np.argmax(far)), far.shape)
            why = (f"{p.ids[i]} at {far[j, i]:.3g} m from the base, farther than "
                   f"max_obstacle_distance = {cfg.max_obstacle_distance:g} m")
    return why or _ids("obstacle", cfg.obstacle_ids, p.ids)
