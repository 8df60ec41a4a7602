"""Command watchdog and lockstep matching (no ROS): which torque the simulation applies each step.

- :class:`Watchdog`: no valid command for longer than ``timeout`` → engaged (the world applies its
  safe hold, :meth:`sim_bridge.world.SimWorld.hold_torque`) until the next valid command, which
  releases it. The clock is the caller's (wall time in the node, any monotonic time in tests).
- :func:`classify_stamp`: in lockstep (docs/lockstep_protocol.md) the command for step k is the one
  labelled t_k, or an unlabelled one; a label before t_k answers an older state (stale), a label
  after t_k answers a state not yet published (unexpected). Labels are compared in integer
  nanoseconds, the resolution of the label itself.
"""

from __future__ import annotations

import enum


class Match(enum.Enum):
    CURRENT = "current"       # labelled t_k, or unlabelled: the answer for this step
    STALE = "stale"           # labelled with an earlier step
    UNEXPECTED = "unexpected"  # labelled with a later step


def classify_stamp(stamp: float | None, t_k_ns: int) -> Match:
    """How a command labelled ``stamp`` [s] (None = unlabelled) relates to step time t_k [ns]."""
    if stamp is None:
        return Match.CURRENT
    s_ns = int(round(stamp * 1e9))
    if s_ns == t_k_ns:
        return Match.CURRENT
    return Match.STALE if s_ns < t_k_ns else Match.UNEXPECTED


class Watchdog:
    """Engages when no valid command came for more than ``timeout`` [s]; a valid command releases it."""

    def __init__(self, timeout: float, now: float = 0.0):
        self.timeout = float(timeout)
        if not self.timeout > 0:
            raise ValueError(f"watchdog timeout must be > 0, got {timeout}")
        self.last_valid = now
        self.engaged = False
        self.engagements = 0
        self.releases = 0

    def feed(self, now: float) -> bool:
        """A valid command arrived at ``now``; returns True if this released an engaged hold."""
        self.last_valid = now
        if self.engaged:
            self.engaged = False
            self.releases += 1
            return True
        return False

    def expired(self, now: float) -> bool:
        """True if more than ``timeout`` passed since the last valid command (checked at ``now``)."""
        return now - self.last_valid > self.timeout

    def engage(self) -> bool:
        """Engage the hold; returns True if it was not engaged before."""
        if self.engaged:
            return False
        self.engaged = True
        self.engagements += 1
        return True

    def check(self, now: float) -> bool:
        """Engage if expired; returns whether the hold is engaged."""
        if not self.engaged and self.expired(now):
            self.engage()
        return self.engaged
