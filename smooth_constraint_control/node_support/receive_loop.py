"""The 1 ms path of a node without rclpy's executor: subscriptions and timers through one rcl wait
set built once (:class:`WaitSetTaker`), the rest (parameter services, QoS events, guard
conditions) through rclpy's ``SingleThreadedExecutor``, each node every ``slow_period``, when the
caller's wait has room for it (:class:`ReceiveLoop`).

Why: ``SingleThreadedExecutor.spin_once`` rebuilds its wait set from every entity of every node in
Python on each call (a parameter service node has ~8 services and ~10 QoS event waitables besides
its subscriptions) and runs one callback per call, wrapped in a Task; with 1 kHz messages that
overhead, not the nodes' work, bounded the system (benchmarks/system_rate.py). The wait set here
holds only what the 1 ms path needs, is refilled from the same handles each wait, and a ready
subscription is drained (its messages taken in order, up to ``DRAIN_LIMIT``) before the next wait.

The callbacks are the nodes' own, called with what rclpy would pass (the message, or the
serialized bytes of a ``raw`` subscription); an exception in one propagates to the caller, as
from ``spin_once``. A wait releases the GIL (rcl_wait), so another thread of the process runs.
"""

from __future__ import annotations

import time
from contextlib import ExitStack
from typing import Callable, Iterable, Sequence

from rclpy.executors import SingleThreadedExecutor, TimeoutException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.subscription import Subscription

#: [s] wall time between two passes of rclpy's executor over the entities not on the 1 ms path
#: (parameter services, QoS events): the latency of a ``ros2 param set``, not of the control loop
SLOW_PERIOD = 0.1
#: at most this many of those callbacks per pass
SLOW_BATCH = 32
#: at most this many messages of one subscription per wait
DRAIN_LIMIT = 16
#: [s] a slow pass this overdue runs even in a wait without room for it
SLOW_MAX_DELAY = 1.0


class WaitSetTaker:
    """One rcl wait set over fixed subscriptions and timers, usable from any one thread.

    :meth:`wait` blocks until one is ready or ``timeout`` s pass, then calls the callback of
    every ready entity: each message of a ready subscription (drained), each ready timer."""

    def __init__(self, context, subscriptions: Iterable[Subscription] = (), timers: Iterable = ()):
        self._context = context
        self._stack: ExitStack | None = None
        self._subs: list = []
        self._timers: list = []
        self._wait_set = None
        self.set_entities(subscriptions, timers)

    def set_entities(self, subscriptions: Iterable[Subscription], timers: Iterable) -> None:
        """(Re)build the wait set; the handles stay in use (not destroyed under it) until
        :meth:`close` or the next call."""
        self.close()
        stack = ExitStack()
        try:
            stack.enter_context(self._context.handle)
            subs = [(s, s.handle) for s in subscriptions]
            timers = [(t, t.handle) for t in timers]
            for _, handle in subs + timers:   # held (not destroyed under the wait set) until close
                stack.enter_context(handle)
            self._wait_set = _rclpy.WaitSet(len(subs), 0, len(timers), 0, 0, 0,
                                            self._context.handle)
        except BaseException:
            stack.close()
            raise
        self._stack = stack
        self._subs = [(h, h.pointer, s.msg_type, s.raw, s.callback,
                       s._callback_type is Subscription.CallbackType.MessageOnly)
                      for s, h in subs]
        self._timers = [(h, h.pointer, t.callback) for t, h in timers]

    def close(self) -> None:
        if self._stack is not None:
            self._stack.close()
        self._stack, self._wait_set, self._subs, self._timers = None, None, [], []

    def wait(self, timeout: float) -> None:
        """Wait up to ``timeout`` s (0: poll) and dispatch what is ready."""
        ws = self._wait_set
        if ws is None or not (self._subs or self._timers):   # rcl refuses an empty wait set
            time.sleep(max(timeout, 0.0))
            return
        ws.clear_entities()
        for entry in self._subs:
            ws.add_subscription(entry[0])
        for entry in self._timers:
            ws.add_timer(entry[0])
        ws.wait(max(int(timeout * 1e9), 0))
        if self._subs:
            ready = ws.get_ready_entities("subscription")
            if ready:
                for handle, ptr, msg_type, raw, callback, message_only in self._subs:
                    if ptr in ready:
                        _drain(handle, msg_type, raw, callback, message_only)
        if self._timers:
            ready = ws.get_ready_entities("timer")
            if ready:
                for handle, ptr, callback in self._timers:
                    if ptr in ready and handle.is_timer_ready():
                        handle.call_timer()
                        callback()


def _drain(handle, msg_type, raw: bool, callback: Callable, message_only: bool) -> None:
    """The messages the subscription holds, in order, to its callback: at most DRAIN_LIMIT per
    wait, so that a topic arriving faster than its callback runs does not starve the others (the
    rest is taken after the next wait, which returns at once)."""
    for _ in range(DRAIN_LIMIT):
        taken = handle.take_message(msg_type, raw)
        if taken is None:
            return
        if message_only:
            callback(taken[0])
        else:
            callback(*taken)


class _RestExecutor(SingleThreadedExecutor):
    """rclpy's executor for what the wait set does not take (services, events, guards)."""

    def __init__(self, context, taken: set):
        super().__init__(context=context)
        self._taken = taken

    def can_execute(self, entity) -> bool:
        return id(entity) not in self._taken and super().can_execute(entity)


class ReceiveLoop:
    """Spin ``nodes``: their subscriptions and timers through a :class:`WaitSetTaker`,
    everything else through rclpy's executor, one node at a time, each every ``slow_period`` s.
    New subscriptions or timers (the recorder subscribes on discovery) are picked up at the next
    slow pass.

    A slow pass (rclpy builds a wait set over every service and event of the node: 0.3-1 ms
    measured) runs within a :meth:`spin_once` whose ``timeout`` has room for it (its cost: the
    longest recent pass), so a caller waiting for a deadline (the sim's real-time loop) does not
    overrun for it; one that never has the room gets it anyway once it is ``SLOW_MAX_DELAY``
    overdue."""

    def __init__(self, nodes: Sequence[Node], slow_period: float = SLOW_PERIOD):
        self.nodes = list(nodes)
        self._context = self.nodes[0].context
        self._taken: set[int] = set()
        self._slow = []
        for node in self.nodes:
            executor = _RestExecutor(self._context, self._taken)
            executor.add_node(node)
            self._slow.append(executor)
        self.slow_period = slow_period
        self._next_slow = 0.0
        self._turn = 0                 # the node whose slow pass is next
        self.slow_cost = 0.0           # [s] the longest recent slow pass (decaying)
        self._signature: tuple = ()
        self._taker = WaitSetTaker(self._context)
        self._refresh()

    def _refresh(self) -> None:
        subs = [s for n in self.nodes for s in n.subscriptions]
        timers = [t for n in self.nodes for t in n.timers]
        signature = tuple(id(e) for e in subs + timers)
        if signature != self._signature:
            self._signature = signature
            self._taken.clear()
            self._taken.update(signature)
            self._taker.set_entities(subs, timers)

    def spin_once(self, timeout: float = 0.1) -> None:
        """Run the due slow pass if ``timeout`` has room for it (or it is long overdue), then
        wait for the 1 ms path's entities up to the rest of ``timeout`` (at most until the next
        slow pass) and run what is ready."""
        now = time.monotonic()
        overdue = now - self._next_slow
        if overdue >= 0 and (timeout >= self.slow_cost or overdue >= SLOW_MAX_DELAY):
            self._slow_pass(now)
            done = time.monotonic()
            timeout, now = max(timeout - (done - now), 0.0), done
        due = self._next_slow - now
        self._taker.wait(min(timeout, due) if due > 0 else timeout)

    def _slow_pass(self, now: float) -> None:
        executor = self._slow[self._turn]
        self._turn = (self._turn + 1) % len(self._slow)
        self._next_slow = now + self.slow_period / len(self._slow)
        handled = 0.0
        try:
            handled = self._run_slow(executor)
            self._refresh()
        finally:
            # the pass's own cost, without the callbacks it ran (a parameter change that rebuilds
            # a node's core must not keep every later pass out of the short waits)
            self.slow_cost = max(0.9 * self.slow_cost, time.monotonic() - now - handled)

    @staticmethod
    def _run_slow(executor: SingleThreadedExecutor) -> float:
        """Every callback of the rest ready now (up to SLOW_BATCH), from one wait; the seconds
        spent in them. An exception of one propagates, as from ``spin_once``."""
        handled = 0.0
        for _ in range(SLOW_BATCH):
            try:
                handler, _entity, _node = executor.wait_for_ready_callbacks(timeout_sec=0)
            except TimeoutException:
                return handled
            t0 = time.monotonic()
            handler()
            handled += time.monotonic() - t0
            exc = handler.exception()
            if exc is not None:
                raise exc
        return handled

    def close(self) -> None:
        """Release the handles (before the nodes are destroyed) and the executor."""
        self._taker.close()
        for executor, node in zip(self._slow, self.nodes):
            executor.remove_node(node)
            executor.shutdown(timeout_sec=0)
