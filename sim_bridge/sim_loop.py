"""The stepping loop of the sim_bridge node (sim_bridge/node.py's module docstring: the two
modes), as a mixin of :class:`~.node.SimBridgeNode`: lockstep (publish the state of step k, await
the command labelled t_k, step) and real time (step at dt / ``real_time_factor`` of wall clock
with the latest valid command). The loop runs in the node's own thread or in the caller's
(:meth:`SimLoop.run_here`: it executes the callbacks itself while it waits)."""

from __future__ import annotations

import os
import queue
import threading
import time
from typing import Callable

from .command_intake import Command, Verdict
from .watchdog import Match


def middleware_threads() -> list[int]:
    """The native ids of this process's threads that Python did not start (the middleware's:
    Fast DDS's reception, event and discovery threads); none where /proc is not there."""
    python = {t.native_id for t in threading.enumerate()}
    try:
        return [tid for tid in map(int, os.listdir("/proc/self/task")) if tid not in python]
    except OSError:
        return []


class RealtimePriority:
    """The calling thread under SCHED_FIFO ``priority`` inside the ``with`` block, and the
    process's middleware threads (:func:`middleware_threads`) under SCHED_FIFO ``middleware``
    (0: left alone); every thread's policy as before after it (``priority`` 0: nothing changed).
    Not permitted here (no CAP_SYS_NICE, an rtprio limit, not Linux), or a single CPU (the loop
    would take it from the nodes it waits for): one warning and the threads keep their
    scheduler.

    Why the middleware threads too: the loop waits for the command a Fast DDS reception thread
    delivers, and its publishes take locks that thread and the event thread hold; at normal
    priority on a busy 2-core host they waited milliseconds for a CPU while the loop, under
    SCHED_FIFO, waited for them (benchmarks/system_rate.py: about half the overruns of the
    loop alone under SCHED_FIFO). Threads the middleware starts inside the block keep the
    default scheduler."""

    def __init__(self, priority: int, logger, middleware: int = 0):
        self.priority, self.middleware, self.logger = priority, middleware, logger
        self._before = None
        self._others: list[tuple[int, int, os.sched_param]] = []

    @property
    def applied(self) -> bool:
        """The thread runs under SCHED_FIFO (inside the block)."""
        return self._before is not None

    @property
    def middleware_threads(self) -> list[int]:
        """The middleware threads under SCHED_FIFO ``middleware`` (inside the block)."""
        return [tid for tid, _, _ in self._others]

    def __enter__(self):
        if self.priority <= 0:
            return self
        if len(os.sched_getaffinity(0)) < 2:
            # the loop at RT priority would take the one CPU from the nodes it waits for
            self.logger.warning(f"thread_priority {self.priority}: one CPU only; the loop runs "
                                "under the default scheduler")
            return self
        try:
            before = (os.sched_getscheduler(0), os.sched_getparam(0))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
        except (OSError, AttributeError) as exc:
            self.logger.warning(f"thread_priority {self.priority}: SCHED_FIFO not permitted "
                                f"({exc}); the loop runs under the default scheduler")
            return self
        self._before = before
        if self.middleware > 0:
            self._raise_middleware()
        self.logger.info(f"the loop's thread runs under SCHED_FIFO priority {self.priority}"
                         + (f", {len(self._others)} middleware threads under {self.middleware}"
                            if self._others else ""))
        return self

    def _raise_middleware(self) -> None:
        for tid in middleware_threads():
            try:
                before = (os.sched_getscheduler(tid), os.sched_getparam(tid))
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(self.middleware))
            except ProcessLookupError:    # the thread ended meanwhile
                continue
            except OSError as exc:
                self.logger.warning(f"middleware_priority {self.middleware}: thread {tid} not "
                                    f"raised ({exc})")
                continue
            self._others.append((tid, *before))

    def __exit__(self, *_exc) -> None:
        for tid, policy, param in self._others:
            try:
                os.sched_setscheduler(tid, policy, param)
            except ProcessLookupError:
                pass
            except OSError as exc:
                self.logger.warning(f"middleware thread {tid}'s scheduler not restored: {exc}")
        self._others = []
        if self._before is not None:
            policy, param = self._before
            try:
                os.sched_setscheduler(0, policy, param)
            except OSError as exc:
                self.logger.warning(f"the loop's scheduler not restored: {exc}")
            self._before = None


class SimLoop:
    """The loop's methods; the state (world, intake, watchdog, inbox, publishers) is the node's."""

    def run_here(self, spin: Callable[[float], None]) -> None:
        """The loop in the caller's thread (a node built with ``own_thread=False``) until the
        scenario's end or :meth:`stop_loop`; ``spin(timeout)`` executes the callbacks that are
        ready (the command's among them), waiting up to ``timeout`` s for one."""
        if self._thread is not None:
            raise RuntimeError("run_here: this node's loop runs in its own thread")
        self._idle = spin
        self._run()

    def _sleep_until(self, deadline: float) -> None:
        while not self._stop.is_set() and (remaining := deadline - time.monotonic()) > 0:
            self._idle(remaining)

    def _next_command(self, timeout: float) -> Command:
        """The next received command, waiting up to ``timeout`` s; queue.Empty if none came."""
        if self._thread is not None:
            return self._inbox.get(timeout=timeout)
        if self._inbox.empty():
            self._idle(timeout)          # the callbacks, this node's _on_command among them
        return self._inbox.get_nowait()

    def _run_lockstep(self) -> None:
        self._wait_for_peers()
        w = self.world
        while not w.done and not self._stop.is_set():
            k = w.k
            self._publish_state(k)
            tau = self._await_command(k)
            if self._stop.is_set():
                return
            self._step(tau)
            self._after_step()

    def _await_command(self, k: int):
        """The command for step k (lockstep), or None → safe hold; see the module docstring."""
        t_k_ns = self.player.t_ns(k)
        wd = self.watchdog
        if wd.engaged:
            wait = self.scenario.dt / self.config.real_time_factor
        else:
            wait = (self.config.startup_timeout if k == 0 else self.config.command_timeout)
        deadline = time.monotonic() + wait
        while not self._stop.is_set():
            remaining = deadline - time.monotonic()
            try:   # at least one look, even with the wait over (the engaged watchdog's dt / rtf)
                cmd = self._next_command(min(max(remaining, 0.0), 0.1))
            except queue.Empty:
                if remaining <= 0:
                    break
                continue
            verdict, match, why = self.intake.lockstep(cmd, t_k_ns)
            if verdict is Verdict.HOLD:        # the answer to this step is unusable
                return self._reject(cmd)
            if verdict is Verdict.APPLY:
                self._feed_watchdog()
                return cmd.tau
            if match is Match.STALE and wd.engaged:   # the controller is back: await this step
                self._feed_watchdog()
                deadline = time.monotonic() + self.config.command_timeout
            elif match is not Match.STALE:
                self._skipped(why)
        if not self._stop.is_set() and wd.engage():
            self.get_logger().warning(
                f"watchdog: no command for t = {k * self.scenario.dt:.3f} s within {wait} s: safe hold")
            self._publish_diagnostics("watchdog engaged: safe hold")
        return None

    def _feed_watchdog(self) -> None:
        if self.watchdog.feed(time.monotonic()):
            self.get_logger().info(f"watchdog released at t = {self.world.t:.3f} s: commands are back")
            self._publish_diagnostics("watchdog released")

    def _run_realtime(self) -> None:
        self._wait_for_peers()
        cfg = self.config
        with RealtimePriority(cfg.thread_priority, self.get_logger(), cfg.middleware_priority):
            self._free_run()

    def _free_run(self) -> None:
        w, wd = self.world, self.watchdog
        wd.feed(time.monotonic())
        # step 0 as in lockstep: the controller's answer to the first state is awaited (up to
        # startup_timeout), so a live start has no safe-hold step before the first command
        self._publish_state(w.k)
        latest = self._await_command(w.k)
        if self._stop.is_set():
            return
        self._step(latest)
        self._after_step()
        next_deadline = time.monotonic()
        while not w.done and not self._stop.is_set():
            self._publish_state(w.k)
            rejected = None
            while True:
                try:
                    cmd = self._inbox.get_nowait()
                except queue.Empty:
                    break
                verdict, why = self.intake.realtime(cmd)
                if verdict is Verdict.APPLY:
                    latest = cmd.tau
                    self._feed_watchdog()
                elif verdict is Verdict.HOLD:
                    rejected = self._reject(cmd)
                else:
                    self._skipped(why)
            if not wd.engaged and wd.check(time.monotonic()):
                self.get_logger().warning(
                    f"watchdog: no valid command for {wd.timeout} s: safe hold", throttle_duration_sec=1.0)
                self._publish_diagnostics("watchdog engaged: safe hold")
            tau = rejected if rejected is not None else (None if wd.engaged else latest)
            self._step(tau)
            self._after_step()
            next_deadline += self.scenario.dt / self.config.real_time_factor
            now = time.monotonic()
            if now > next_deadline:
                self.overruns += 1
                next_deadline = now
                self._idle(0.0)    # the callbacks still run (run_here: commands, signals, peers)
            else:
                self._sleep_until(next_deadline)

    def _after_step(self) -> None:
        if self.world.k % self._diag_every == 0:
            self._publish_diagnostics("running")

