"""The controller's lockstep gate (docs/lockstep_protocol.md, step 3), without ROS.

A state stamped t_k waits until, for every smoothed topic the controller uses, a message
stamped at the MPC step ⌊t_k / T⌋·T or later is held: the obstacles when there are obstacles,
the force limits in force mode, the radii once a radii message was seen (or with
``lockstep_wait_radii``). States are answered in arrival order. When the oldest one has waited
longer than ``lockstep_timeout`` (wall time, the caller's clock), every waiting state is answered
with what is held and marked late (the node then logs an ERROR: stale bounds are conservative).
Without lockstep (real time) only the first state waits, for the first message of each of those
topics (so the run's first command is not computed without its obstacles), up to the same
timeout; every later state is answered at once.

The node and the in-process loop (``system.closed_loop``) use the same gate.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np

KINDS = ("obstacles", "radii", "force")


@dataclass
class PendingState:
    """A received state waiting for its answer (q, q̇ in URDF joint order; ``bad`` = why unusable)."""

    stamp: float
    q: np.ndarray | None
    qd: np.ndarray | None
    arrived: float                          # wall time of arrival [s]
    issues: list = field(default_factory=list)
    bad: str = ""


class LockstepGate:
    def __init__(self, enabled: bool, mpc_step: float, uses_obstacles: bool, uses_force: bool,
                 wait_radii: bool = False):
        self.enabled = bool(enabled)
        self.mpc_step = float(mpc_step)
        self.uses_obstacles, self.uses_force = bool(uses_obstacles), bool(uses_force)
        self.wait_radii = bool(wait_radii)
        self.held = dict.fromkeys(KINDS, -math.inf)   # newest accepted stamp per smoothed topic
        self.pending: deque[PendingState] = deque()
        self.started = False                          # a state was answered (real time: no wait)

    def received(self, kind: str, stamp: float) -> None:
        """A smoothed message of ``kind`` stamped ``stamp`` was accepted."""
        self.held[kind] = max(self.held[kind], stamp)
        if kind == "radii":
            self.wait_radii = True

    def needed(self) -> list[str]:
        need = []
        if self.uses_obstacles:
            need.append("obstacles")
            if self.wait_radii:
                need.append("radii")
        if self.uses_force:
            need.append("force")
        return need

    def ready(self, stamp: float) -> bool:
        """The bounds of the MPC step of ``stamp`` are held (without lockstep: after the first
        answer always, before it once a message of each needed topic is held)."""
        if not self.enabled:
            return self.started or all(self.held[k] > -math.inf for k in self.needed())
        step = math.floor(stamp / self.mpc_step + 1e-6) * self.mpc_step - 1e-6
        return all(self.held[k] >= step for k in self.needed())

    def push(self, state: PendingState) -> None:
        self.pending.append(state)

    def overdue(self, now: float, timeout: float) -> bool:
        """The oldest waiting state has waited longer than ``timeout`` [s]."""
        return bool(self.pending) and now - self.pending[0].arrived > timeout

    def pop(self, force: bool = False) -> Iterator[tuple[PendingState, bool]]:
        """(state, late) for every state that can be answered now, in arrival order; with
        ``force`` every waiting state (late when its bounds are not there)."""
        while self.pending:
            head = self.pending[0]
            on_time = bool(head.bad) or self.ready(head.stamp)
            if not on_time and not force:
                return
            self.pending.popleft()
            self.started = True
            yield head, not on_time
