"""Previews stamped ahead of a lagging sim clock, held until it reaches them (free running).

A free-running smoother steps on its own view of sim time, rclpy's ``/clock`` subscription, which
is taken in the same executor as the previews: after a stretch without a CPU the node can hold
the sim's preview of t_k while its clock still says t_k - 20 ms (measured: "stamp 12.880 s is
ahead of sim time 12.869 s" in a real-time E2 run on a loaded host). :mod:`.preview_check` refuses a preview
stamped more than ``future_tolerance`` ahead (so that one early stamp never locks later on-time
previews out), and the sim's own preview would be lost with its news (an obstacle's jump). Such
a preview, at most ``future_hold`` ahead, is held here instead -- the newest one per kind -- and
offered again to the core once sim time + ``future_tolerance`` reaches its stamp, where it is
checked like any other; farther ahead it is refused at once as before (a 0.9 s-ahead preview of a
careless publisher). Only a preview that passes every check that does not depend on time is
held (a bad one is refused at once, with its reason, and never displaces a held good one). An
on-time preview as new or newer drops the held one (it says more).
"""

from __future__ import annotations

from smooth_constraint_control.contract.bounds import ForceLimitPreview

from .config import SmootherConfig
from .preview_check import force_preview_problem, obstacle_preview_problem

HELD, SUPERSEDED = "held", "superseded"


class PreviewHold:
    """The held preview of each kind (``"force_limit_preview"``, ``"obstacle_preview"``)."""

    def __init__(self) -> None:
        self._held: dict[str, object] = {}

    def offer(self, cfg: SmootherConfig, kind: str, preview, now: float) -> str | None:
        """:data:`HELD` if ``preview`` is now held: stamped after ``now + future_tolerance``, at
        most ``future_hold`` after ``now``, good but for its time (preview_check without a
        ``now``); :data:`SUPERSEDED` if so but a newer one of its kind is held already (it is
        dropped); None otherwise (not for the hold: the caller checks it as any other)."""
        ahead = preview.stamp - now
        if not cfg.future_tolerance + 1e-9 < ahead <= cfg.future_hold + 1e-9:
            return None
        problem = (force_preview_problem if isinstance(preview, ForceLimitPreview)
                   else obstacle_preview_problem)
        if problem(cfg, preview, None, None):
            return None
        held = self._held.get(kind)
        if held is not None and preview.stamp < held.stamp:
            return SUPERSEDED
        self._held[kind] = preview
        return HELD

    def taken(self, kind: str, stamp: float) -> None:
        """A preview of ``kind`` stamped ``stamp`` was kept: a held one no newer is dropped."""
        held = self._held.get(kind)
        if held is not None and held.stamp <= stamp + 1e-9:
            del self._held[kind]

    def due(self, cfg: SmootherConfig, kind: str, now: float):
        """The held preview of ``kind`` (no longer held) if ``now + future_tolerance`` reached its
        stamp, else None."""
        held = self._held.get(kind)
        if held is None or held.stamp > now + cfg.future_tolerance + 1e-9:
            return None
        del self._held[kind]
        return held

    def __len__(self) -> int:
        return len(self._held)
