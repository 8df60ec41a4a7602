"""The launcher's own ROS participant (the probe): the run's start (its first /clock) and end (the
sim's "scenario finished" diagnostics), /clock for the progress bar; and the check that every
node is still alive.

Without a progress bar the probe drops its /clock subscription after the first message: a reader
in another process costs the sim a shared-memory push into that process every step (measured:
E2 lockstep 3 s, the loop 3.86 → 3.34 s composed, 5.85 → 5.03 s four processes, three runs each).
"""

from __future__ import annotations

import os
import threading
import time

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock

from smooth_constraint_control.contract import topics

from .dds import PROFILE_VARS
from .processes import Process, RunError


class Probe:
    """The launcher's own ROS participant: sees the graph, takes /clock (best effort; every one
    with ``follow_clock``, else the first only) and the sim's diagnostics."""

    def __init__(self, env: dict, follow_clock: bool = True):
        saved = {k: os.environ.get(k) for k in PROFILE_VARS}
        os.environ.update({k: env[k] for k in PROFILE_VARS if k in env})  # read at participant creation
        try:
            self.ctx = Context()
            rclpy.init(context=self.ctx)
            self.node = rclpy.create_node(f"run_probe_{os.getpid()}", context=self.ctx,
                                          start_parameter_services=False)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        self.sim_time: float | None = None
        #: (monotonic wall time, sim time) [s] of the first and the latest /clock received
        self.first_clock: tuple[float, float] | None = None
        self.last_clock: tuple[float, float] | None = None
        #: monotonic wall time [s] the sim's "scenario finished" diagnostics arrived
        self.finished: float | None = None
        self._follow = follow_clock
        self._clock_sub = self.node.create_subscription(
            Clock, topics.CLOCK, self._on_clock,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.node.create_subscription(
            DiagnosticArray, topics.SIM_DIAGNOSTICS, self._on_diagnostics,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        self._executor = SingleThreadedExecutor(context=self.ctx)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name="run_probe", daemon=True)
        self._thread.start()

    def _on_clock(self, msg) -> None:
        self.sim_time = msg.clock.sec + msg.clock.nanosec * 1e-9
        self.last_clock = (time.monotonic(), self.sim_time)
        if self.first_clock is None:
            self.first_clock = self.last_clock

    def _on_diagnostics(self, msg) -> None:
        if any(st.name == "sim_bridge" and st.message.startswith(topics.SIM_FINISHED)
               for st in msg.status):
            self.finished = time.monotonic()

    def _spin(self) -> None:
        try:
            while self.ctx.ok():
                self._executor.spin_once(timeout_sec=0.05)
                if not self._follow and self.first_clock is not None and self._clock_sub is not None:
                    self.node.destroy_subscription(self._clock_sub)   # the start is known
                    self._clock_sub = None
        except Exception:  # noqa: BLE001 - the context was shut down under the spin
            pass

    def close(self) -> None:
        rclpy.try_shutdown(context=self.ctx)
        self._thread.join(2.0)


def check_alive(procs: list[Process], when: str, skip: Process | None = None) -> None:
    for p in procs:
        if p is not skip and not p.alive():
            raise RunError(f"{p.name} exited with {p.popen.returncode} {when} (log: {p.log})")
