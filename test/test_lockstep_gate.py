"""whole_body_controller.lockstep.LockstepGate (no ROS): in lockstep each state waits for the
bounds of its MPC step; in real time only the run's first state waits, for the first message of
each smoothed topic it needs (up to the timeout, then answered late), and every later state is
answered at once whatever the bounds' age (bound_inputs handles stale ones)."""

from __future__ import annotations

import numpy as np

from whole_body_controller.lockstep import LockstepGate, PendingState


def state(t: float, arrived: float = 0.0) -> PendingState:
    return PendingState(t, np.zeros(7), np.zeros(7), arrived)


def answered(gate: LockstepGate, force: bool = False) -> list[tuple[float, bool]]:
    return [(s.stamp, late) for s, late in gate.pop(force)]


def test_real_time_the_first_state_waits_for_the_first_bounds_then_none_waits():
    gate = LockstepGate(False, 0.01, uses_obstacles=True, uses_force=True)
    gate.push(state(0.0))
    assert answered(gate) == []
    gate.received("obstacles", 0.0)
    assert answered(gate) == []                     # the force limits are needed too
    assert not gate.overdue(0.4, 0.5) and gate.overdue(0.6, 0.5)
    gate.received("force", 0.0)
    assert answered(gate) == [(0.0, False)]
    for t in (0.001, 0.5, 3.0):                     # bounds 3 s old: answered at once anyway
        gate.push(state(t))
        assert answered(gate) == [(t, False)]


def test_real_time_a_first_state_forced_late_and_then_no_wait():
    gate = LockstepGate(False, 0.01, uses_obstacles=True, uses_force=False)
    gate.push(state(0.0))
    assert answered(gate, force=True) == [(0.0, True)]     # no smoother: late, once
    gate.push(state(0.001))
    assert answered(gate) == [(0.001, False)]


def test_real_time_without_smoothed_topics_nothing_waits():
    gate = LockstepGate(False, 0.01, uses_obstacles=False, uses_force=False)
    gate.push(state(0.0))
    assert answered(gate) == [(0.0, False)]


def test_lockstep_every_mpc_step_waits_for_its_bounds():
    gate = LockstepGate(True, 0.01, uses_obstacles=True, uses_force=False)
    gate.received("obstacles", 0.0)
    gate.push(state(0.005))
    assert answered(gate) == [(0.005, False)]
    gate.push(state(0.012))                          # the next MPC step: its bounds not yet held
    assert answered(gate) == []
    gate.received("obstacles", 0.01)
    assert answered(gate) == [(0.012, False)]
