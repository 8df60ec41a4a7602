"""A state answered late (real time): where the arm is when its command applies.

In real time the sim does not wait: a state answered ``age = now - t`` after its stamp ``t`` gets a
command the arm receives about ``age`` later, the sim having applied the last command meanwhile
(sim_bridge ``command_reuse_steps``). The tick then takes the state advanced by that age under the
last commanded joint acceleration q̈_prev (the QP's own q̈ of the last tick, the one the arm follows
while the last command applies), at time ``t + h``:

    h = min(age, h_max)   if age > dt / 2 (the sim has taken at least one more step), else 0
    q̂ = q + q̇ h + ½ q̈_prev h²,   q̂̇ = q̇ + q̈_prev h

so its constraints (eq. 4-8: joint limits, obstacle distances and their rates) hold for the arm as
it will be, not as it was. Lockstep never answers late (the sim waits for each answer).
"""

from __future__ import annotations

import numpy as np


#: a state older than this many horizons is not late: its clock is not the node's (a node with
#: use_sim_time false answering sim-time stamps); it is answered as it is (ClockMismatch)
MISMATCH_HORIZONS = 10.0


class ClockMismatch(ValueError):
    """The state's stamp and the node's clock are not the same clock."""


def late_horizon(stamp: float, now: float | None, dt: float, h_max: float) -> float:
    """h [s] by which a state stamped ``stamp`` is advanced when answered at ``now`` (None: not
    known, as in lockstep); 0 for a state at most half a step old, or with ``h_max`` 0;
    ClockMismatch for one older than MISMATCH_HORIZONS horizons."""
    if now is None or h_max <= 0.0:
        return 0.0
    age = now - stamp
    if age > MISMATCH_HORIZONS * h_max:
        raise ClockMismatch(f"a state {age:.3g} s older than the node's clock: not advanced "
                            "(the stamps and the node's clock differ: use_sim_time?)")
    return min(age, h_max) if age > 0.5 * dt else 0.0


def advanced(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray | None,
             h: float) -> tuple[np.ndarray, np.ndarray]:
    """(q̂, q̂̇): the state advanced by ``h`` under the constant acceleration ``qdd`` (None: 0)."""
    if qdd is None:
        return q + qd * h, qd.copy()
    return q + qd * h + 0.5 * h * h * qdd, qd + qdd * h
