"""The stepping loop of the sim_bridge node (sim_bridge/node.py's module docstring: the two
modes), as a mixin of :class:`~.node.SimBridgeNode`: lockstep (publish the state of step k, await
the command labelled t_k, step) and real time (step at dt / ``real_time_factor`` of wall clock
with the latest valid command). The loop runs in the node's own thread or in the caller's
(:meth:`SimLoop.run_here`: it executes the callbacks itself while it waits)."""

from __future__ import annotations

import math
import queue
import time
from typing import Callable

from smooth_constraint_control.node_support.realtime import CpuLatency, RealtimePriority

from .command_intake import Command, Verdict
from .watchdog import Match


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
            wait = ((self.config.startup_timeout or math.inf) if k == 0
                    else self.config.command_timeout)
            if k == 0:
                self.get_logger().info("waiting for the controller's command for step 0"
                                       + ("" if math.isinf(wait) else f" (up to {wait:g} s)"))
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
        logger = self.get_logger()
        with RealtimePriority(cfg.thread_priority, logger, cfg.middleware_priority), \
                CpuLatency(cfg.cpu_dma_latency, logger):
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
            rejected, fresh = None, False
            while True:
                try:
                    cmd = self._inbox.get_nowait()
                except queue.Empty:
                    break
                verdict, why = self.intake.realtime(cmd)
                if verdict is Verdict.APPLY:
                    latest, fresh = cmd.tau, True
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
            applying = tau is latest and latest is not None
            if not self.intake.reuse(fresh, applying) and applying:
                tau = None
                self.get_logger().warning(
                    f"no new command for {self.intake.age} steps (command_reuse_steps "
                    f"{self.intake.reuse_steps}): safe hold until one comes "
                    f"({self.intake.expired} steps so far)", throttle_duration_sec=1.0)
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
        if self._view is not None:
            self._sync_view()

