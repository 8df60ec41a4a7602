"""node_support.lifecycle.CallerSpin, the spin of a loop that runs in the caller's thread
(SimBridgeNode.run_here): a pass of the receive loop per call; the loop ended (and the receive
loop no longer spun) once a stop signal came, the context is down or a callback raised, which
reraise() raises again."""

from __future__ import annotations

import signal

import pytest

pytest.importorskip("rclpy")
from smooth_constraint_control.node_support.lifecycle import CallerSpin, StopSignals  # noqa: E402


class FakeLoop:
    def __init__(self, fail_at=None):
        self.timeouts, self.fail_at = [], fail_at

    def spin_once(self, timeout):
        self.timeouts.append(timeout)
        if len(self.timeouts) == self.fail_at:
            raise ValueError("a node's callback raised")


class FakeContext:
    def __init__(self):
        self.up = True

    def ok(self):
        return self.up


@pytest.fixture
def stop():
    s = StopSignals()
    yield s
    for sig in StopSignals.SIGNALS:
        signal.signal(sig, signal.SIG_DFL)


def test_each_call_is_one_pass_until_a_stop_signal(stop):
    loop, ended = FakeLoop(), []
    spin = CallerSpin(loop, stop, FakeContext(), lambda: ended.append(1))
    spin(0.1)
    spin(0.0)
    assert loop.timeouts == [0.1, 0.0] and not ended
    stop._on_signal(signal.SIGTERM, None)
    assert stop.count == 1 and stop.requested.is_set()
    spin(0.1)
    assert loop.timeouts == [0.1, 0.0] and ended == [1]
    spin.reraise()                                   # nothing failed: no exception


def test_a_shut_down_context_ends_the_loop(stop):
    loop, ctx, ended = FakeLoop(), FakeContext(), []
    spin = CallerSpin(loop, stop, ctx, lambda: ended.append(1))
    ctx.up = False
    spin(0.1)
    assert loop.timeouts == [] and ended == [1]


def test_a_failed_callback_ends_the_loop_and_is_raised_again(stop):
    loop, ended = FakeLoop(fail_at=2), []
    spin = CallerSpin(loop, stop, FakeContext(), lambda: ended.append(1))
    spin(0.1)
    spin(0.1)                                        # raises inside: kept, the loop ended
    assert ended == [1]
    spin(0.1)                                        # no further pass after a failure
    assert len(loop.timeouts) == 2 and ended == [1, 1]
    with pytest.raises(ValueError, match="callback raised"):
        spin.reraise()
