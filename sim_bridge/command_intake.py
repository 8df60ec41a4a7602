"""Which received command drives the arm (no ROS): the sim's side of the lockstep protocol and its
refusals (docs/lockstep_protocol.md, docs/system.md "Reliability and security").

- An unlabelled command (no ``joints@<stamp>`` label: not an answer of the controller) is refused
  and counted unless ``accept_unlabelled_commands``: any participant of the domain can publish on
  ``/effort_controller/commands``, and only the controller's answers may drive the arm.
- Lockstep: the command for step k is the one labelled t_k (:func:`.watchdog.classify_stamp`); a
  label before t_k is stale, after it unexpected (both dropped and counted). An invalid command
  (wrong length, NaN/inf) labelled t_k is the step's answer and unusable: the safe hold for the
  step; an invalid one that is not the answer is refused and counted, never applied.
- Real time: the latest valid labelled command is applied; an invalid one gives the hold for the
  step. A step without a new one applies the last again for at most ``command_reuse_steps``
  steps in a row, then the safe hold until a new one comes (:meth:`CommandIntake.reuse`; both
  counted): a late command is bridged, a lost controller does not drive on an old torque.
- A command applied beyond the effort limits is clamped by MuJoCo's actuator range; every one is
  counted (:meth:`CommandIntake.clamped`).
- Velocity guard (:meth:`CommandIntake.over_speed`): while a joint is faster than
  ``velocity_guard`` times its velocity limit, the safe hold replaces every command (a labelled
  command from a participant that is not the controller, or a controller gone wrong, cannot keep
  accelerating the arm); the steps are counted.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from .watchdog import Match, classify_stamp


@dataclass
class Command:
    tau: np.ndarray      # as received (invalid ones too: the world rejects and counts them)
    stamp: float | None  # the label's stamp, None = unlabelled
    valid: bool
    error: str = ""


class Verdict(enum.Enum):
    APPLY = "apply"       # the command drives this step
    HOLD = "hold"         # the step's answer is unusable: safe hold for the step
    SKIP = "skip"         # not for this step (stale, unexpected, refused): keep waiting


class CommandIntake:
    def __init__(self, tau_max: np.ndarray, qd_max: np.ndarray, accept_unlabelled: bool = False,
                 velocity_guard: float = 1.2, reuse_steps: int = 5):
        self._tau_max = np.asarray(tau_max, float)
        self._qd_max = np.asarray(qd_max, float)
        self._clamp_at = self._tau_max * (1 + 1e-9)
        self.accept_unlabelled = bool(accept_unlabelled)
        self.velocity_guard = velocity_guard
        self.stale = self.unexpected = self.unlabelled = self.refused = self.clamps = 0
        self.guard_steps = 0
        self.reuse_steps = int(reuse_steps)
        self.reused = self.expired = 0
        self.age = 0     # steps since the last new command (real time)

    @property
    def tau_max(self) -> np.ndarray:
        """Effort limits [N m] (fixed: the checks' thresholds are computed from them once)."""
        return self._tau_max

    @property
    def qd_max(self) -> np.ndarray:
        return self._qd_max

    @property
    def velocity_guard(self) -> float:
        return self._guard

    @velocity_guard.setter
    def velocity_guard(self, value: float) -> None:
        # a live change (parameter callback): a loop thread's step in between sees the new
        # speeds with the old on/off flag, for that one step
        self._guard_speed = float(value) * self._qd_max    # per joint [rad/s]
        self._guard = float(value)

    def lockstep(self, cmd: Command, t_k_ns: int) -> tuple[Verdict, Match | None, str]:
        """What to do with ``cmd`` while waiting for the answer to the step at t_k [ns]."""
        if cmd.stamp is None and not self.accept_unlabelled:
            self.unlabelled += 1
            return Verdict.SKIP, None, "unlabelled"
        match = classify_stamp(cmd.stamp, t_k_ns)
        if not cmd.valid:
            if match is Match.CURRENT:
                return Verdict.HOLD, match, cmd.error
            self.refused += 1
            return Verdict.SKIP, match, f"not the answer to this step: {cmd.error}"
        if match is Match.CURRENT:
            return Verdict.APPLY, match, ""
        if match is Match.STALE:
            self.stale += 1
        else:
            self.unexpected += 1
        return Verdict.SKIP, match, match.value

    def realtime(self, cmd: Command) -> tuple[Verdict, str]:
        """What to do with ``cmd`` in real time (the latest valid one is applied)."""
        if cmd.stamp is None and not self.accept_unlabelled:
            self.unlabelled += 1
            return Verdict.SKIP, "unlabelled"
        if not cmd.valid:
            return Verdict.HOLD, cmd.error
        return Verdict.APPLY, ""

    def reuse(self, fresh: bool, applying: bool) -> bool:
        """Real time, called every step: may this step apply the latest command? A new one
        (``fresh``: received since the previous step) always; an older one while it is at most
        ``reuse_steps`` steps old, then no (the safe hold until a new one). The age counts every
        step, whatever drove it (a held step does not make an old command young); ``applying``:
        the step would apply the latest command, and is counted (``reused_steps`` /
        ``expired_steps``)."""
        self.age = 0 if fresh else self.age + 1
        usable = self.age <= self.reuse_steps
        if applying and not fresh:
            if usable:
                self.reused += 1
            else:
                self.expired += 1
        return usable

    def clamped(self, tau) -> str:
        """'' if τ is within the effort limits, else what is clamped (and it is counted)."""
        if tau is None:
            return ""
        a = np.asarray(tau, float)
        # (count_nonzero: the cheapest "any" of a NumPy bool array, measured)
        if a.shape != self._tau_max.shape or not np.count_nonzero(np.abs(a) > self._clamp_at):
            return ""
        self.clamps += 1
        j = int(np.argmax(np.abs(a) / self.tau_max))
        return f"joint {j + 1} = {a[j]:.4g} N m, limit {self.tau_max[j]:g} N m"

    def over_speed(self, qd) -> str:
        """'' if every joint is within ``velocity_guard`` of its limit (or the guard is off), else
        the fastest one (and the step is counted: the safe hold replaces its command)."""
        if self._guard <= 0.0:
            return ""
        speed = np.abs(np.asarray(qd, float))
        if not np.count_nonzero(speed > self._guard_speed):
            return ""
        ratio = speed / self.qd_max
        self.guard_steps += 1
        j = int(np.argmax(ratio))
        return (f"joint {j + 1} at {qd[j]:.3g} rad/s, beyond velocity_guard = "
                f"{self.velocity_guard:g} x its limit {self.qd_max[j]:g} rad/s")

    def counts(self) -> dict[str, int]:
        return {"stale_commands": self.stale, "unexpected_commands": self.unexpected,
                "unlabelled_commands": self.unlabelled, "refused_commands": self.refused,
                "clamped_commands": self.clamps, "velocity_guard_steps": self.guard_steps,
                "reused_steps": self.reused, "expired_steps": self.expired}
