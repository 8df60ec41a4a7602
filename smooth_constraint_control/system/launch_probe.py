"""The launcher's own ROS participant (the probe): it follows /clock for the progress bar and the
run's wall time; and the check that every node is still alive."""

from __future__ import annotations

import os
import threading
import time

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from smooth_constraint_control.contract import topics

from .dds import PROFILE_VARS
from .processes import Process, RunError


class Probe:
    """The launcher's own ROS participant: sees the graph, follows /clock (best effort)."""

    def __init__(self, env: dict):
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
        self.node.create_subscription(
            Clock, topics.CLOCK, self._on_clock,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self._executor = SingleThreadedExecutor(context=self.ctx)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name="run_probe", daemon=True)
        self._thread.start()

    def _on_clock(self, msg) -> None:
        self.sim_time = msg.clock.sec + msg.clock.nanosec * 1e-9
        self.last_clock = (time.monotonic(), self.sim_time)
        if self.first_clock is None:
            self.first_clock = self.last_clock

    def _spin(self) -> None:
        try:
            while self.ctx.ok():
                self._executor.spin_once(timeout_sec=0.05)
        except Exception:  # noqa: BLE001 - the context was shut down under the spin
            pass

    def close(self) -> None:
        rclpy.try_shutdown(context=self.ctx)
        self._thread.join(2.0)


def check_alive(procs: list[Process], when: str, skip: Process | None = None) -> None:
    for p in procs:
        if p is not skip and not p.alive():
            raise RunError(f"{p.name} exited with {p.popen.returncode} {when} (log: {p.log})")
