"""The launcher's own ROS participant (the probe): it sees the graph for the start gate and
follows /clock for the progress bar; and the Fast DDS discovery profile of a run."""

from __future__ import annotations

import os
import threading
import time
from typing import Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from smooth_constraint_control.contract import topics

from .dds import PROFILE_VARS
from .processes import Process, RunError

#: The endpoints each node creates at start-up (DESIGN.md topic table); the start gate waits
#: until the probe sees all of them. use_sim_time adds a /clock subscription.
ENDPOINTS = {
    "recorder": {"sub": set(topics.RECORDED_TOPICS), "pub": set()},
    "constraint_smoother": {
        "sub": {topics.CLOCK, topics.FORCE_LIMIT_PREVIEW, topics.OBSTACLE_PREVIEW},
        "pub": {topics.SMOOTHED_FORCE_LIMITS, topics.SMOOTHED_OBSTACLES,
                topics.SMOOTHED_OBSTACLE_RADII, topics.MARKERS}},
    "whole_body_controller": {
        "sub": {topics.CLOCK, topics.JOINT_STATES, topics.CONTACT_WRENCH, topics.SMOOTHED_OBSTACLES,
                topics.SMOOTHED_OBSTACLE_RADII, topics.SMOOTHED_FORCE_LIMITS},
        "pub": {topics.EFFORT_COMMANDS, topics.CONTROLLER_DIAGNOSTICS}},
}
SIM_PUBLISHED = (topics.CLOCK, topics.JOINT_STATES, topics.CONTACT_WRENCH,
                 topics.FORCE_LIMIT_PREVIEW, topics.OBSTACLE_PREVIEW, topics.SIM_DIAGNOSTICS)

#: Wall seconds between "the probe sees every endpoint" and starting the sim: time for the other
#: participants to find each other (two lease announcements of DISCOVERY_PROFILE).
DISCOVERY_SETTLE = 1.0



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
        self.node.create_subscription(
            Clock, topics.CLOCK, self._on_clock,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self._executor = SingleThreadedExecutor(context=self.ctx)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name="run_probe", daemon=True)
        self._thread.start()

    def _on_clock(self, msg) -> None:
        self.sim_time = msg.clock.sec + msg.clock.nanosec * 1e-9

    def _spin(self) -> None:
        try:
            while self.ctx.ok():
                self._executor.spin_once(timeout_sec=0.05)
        except Exception:  # noqa: BLE001 - the context was shut down under the spin
            pass

    def missing_endpoints(self, node: str) -> list[str]:
        """Expected endpoints of ``node`` the probe does not see yet."""
        want = ENDPOINTS[node]
        try:
            subs = {t for t, _ in self.node.get_subscriber_names_and_types_by_node(node, "/")}
            pubs = {t for t, _ in self.node.get_publisher_names_and_types_by_node(node, "/")}
        except Exception:  # noqa: BLE001 - NodeNameNonExistentError: not discovered yet
            return [f"node {node}"]
        return ([f"{node} subscription {t}" for t in sorted(want["sub"] - subs)]
                + [f"{node} publisher {t}" for t in sorted(want["pub"] - pubs)])

    def subscriber_counts(self, names: Sequence[str]) -> dict[str, int]:
        return {t: self.node.count_subscribers(t) for t in names}

    def close(self) -> None:
        rclpy.try_shutdown(context=self.ctx)
        self._thread.join(2.0)


def wait_endpoints(probe: Probe, procs: list[Process], nodes: Sequence[str], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while True:
        check_alive(procs, "at start-up")
        missing = [m for n in nodes for m in probe.missing_endpoints(n)]
        if not missing:
            return
        if time.monotonic() > deadline:
            raise RunError(f"not discovered after {timeout} s: {', '.join(missing)}")
        time.sleep(0.05)


def check_alive(procs: list[Process], when: str, skip: Process | None = None) -> None:
    for p in procs:
        if p is not skip and not p.alive():
            raise RunError(f"{p.name} exited with {p.popen.returncode} {when} (log: {p.log})")
