"""``recorder``: every topic of the contract -> a rosbag2 bag with MCAP storage.

Subscribes to each topic as serialized messages (``raw=True``: the CDR bytes are written as
received, never decoded and re-encoded) with reliable QoS and a deep history, and writes them
with :class:`~smooth_constraint_control.recording.writer.BagWriter` (folder with ``metadata.yaml`` and
``<name>_0.mcap``, message definitions embedded). Topic types come from the contract table
(:mod:`.topics`); a listed topic outside the contract is subscribed once it appears in the
graph, with the type it has there.

Log time of a message = the node's clock when the callback runs: sim time (``/clock``) with
``use_sim_time:=true`` (so a bag of a simulated run is on the simulation's time line), system
time otherwise. Publish time = log time (rclpy Jazzy gives raw callbacks no message info).

SIGINT / SIGTERM -> the recorder first writes what it has already received (until the topics are
quiet for 0.2 s, at most ``drain_timeout``), then closes the bag completely (summary, indexes,
metadata.yaml) and exits 0.
SIGKILL -> the .mcap keeps every chunk written so far (a chunk is written when it reaches
``chunk_size`` and at least every ``flush_period`` s); recover with
``python -m smooth_constraint_control.recording.info reindex <bag>`` (docs/recording.md).
"""

from __future__ import annotations

import sys
import time
from typing import Callable
from functools import partial
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.topics import message_class, message_type
from smooth_constraint_control.node_support.lifecycle import (StopSignals, prioritised_spin,
                                                              run_node, spin_until_stopped)
from smooth_constraint_control.node_support.receive_loop import ReceiveLoop
from smooth_constraint_control.node_support.parameters import ConfigParameters

from . import metadata, writer
from .config import RecorderConfig

RELIABILITIES = {"reliable": ReliabilityPolicy.RELIABLE,
                 "best_effort": ReliabilityPolicy.BEST_EFFORT}


def _qos_of_endpoint(qos) -> metadata.QosProfile:
    """An rclpy QoSProfile (as offered by a publisher in the graph) in rosbag2's terms."""
    def t(duration):
        ns = int(duration.nanoseconds)
        return (ns // 1_000_000_000, ns % 1_000_000_000)

    def name(policy):
        return policy.name.lower()

    return metadata.QosProfile(name(qos.history), int(qos.depth), name(qos.reliability),
                             name(qos.durability), t(qos.deadline), t(qos.lifespan),
                             name(qos.liveliness), t(qos.liveliness_lease_duration),
                             bool(qos.avoid_ros_namespace_conventions))


class Recorder(Node):
    """Records serialized messages of the listed topics into one bag until shut down."""

    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        self.parameters = ConfigParameters(self, RecorderConfig, self._apply)
        cfg = self.parameters.config
        output = Path(cfg.output or writer.default_bag_name())
        self._qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=cfg.qos_depth,
                               reliability=RELIABILITIES[cfg.qos_reliability],
                               durability=DurabilityPolicy.VOLATILE)
        try:
            self._bag = writer.BagWriter(output, chunk_size=cfg.chunk_size,
                                         compression=cfg.compression)
        except metadata.BagError as exc:
            raise ConfigError(f"output: {exc}") from None
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._subs = {}
        self._last_message = time.monotonic()
        self._pending = []  # listed topics whose type is not known yet
        for topic in cfg.topics:
            type_name = message_type(topic)
            if type_name is None:
                self._pending.append(topic)
            else:
                self._subscribe(topic, type_name)
        self._flush_timer = None
        self._discovery_timer = None
        self._start_flush_timer(cfg.flush_period)
        if self._pending:
            self._discovery_timer = self.create_timer(cfg.discovery_period, self._discover,
                                                      clock=self._wall)
        self.get_logger().info(
            f"recording {len(self._subs)} topics (+{len(self._pending)} awaiting discovery) to "
            f"{self._bag.path} (chunk {cfg.chunk_size} B, flush every "
            f"{cfg.flush_period} s, use_sim_time="
            f"{self.get_parameter('use_sim_time').value})")

    # -- ROS plumbing --------------------------------------------------------------------------
    @property
    def bag(self) -> writer.BagWriter:
        return self._bag

    def _subscribe(self, topic: str, type_name: str) -> None:
        try:
            cls = message_class(type_name)
        except (ImportError, ValueError) as exc:
            self.get_logger().error(f"{topic}: cannot record type {type_name}: {exc}")
            return
        self._subs[topic] = self.create_subscription(
            cls, topic, partial(self._on_message, topic, type_name), self._qos, raw=True)

    def _on_message(self, topic: str, type_name: str, data: bytes) -> None:
        if self._bag.closed:
            return
        self._last_message = time.monotonic()
        if not self._bag.has_topic(topic):
            offered = [_qos_of_endpoint(e.qos_profile)
                       for e in self.get_publishers_info_by_topic(topic)]
            self._bag.add_topic(topic, type_name, offered)
        self._bag.write(topic, self.get_clock().now().nanoseconds, data)

    def _discover(self) -> None:
        graph = dict(self.get_topic_names_and_types())
        for topic in list(self._pending):
            types = graph.get(topic, [])
            if len(types) == 1:
                self._pending.remove(topic)
                self.get_logger().info(f"{topic}: discovered with type {types[0]}, recording")
                self._subscribe(topic, types[0])
            elif len(types) > 1:
                self.get_logger().warn(f"{topic}: several types {types}, not recorded",
                                       throttle_duration_sec=30.0)
        if not self._pending and self._discovery_timer is not None:
            self._discovery_timer.cancel()

    def _flush(self) -> None:
        self._bag.flush()

    def _start_flush_timer(self, period: float) -> None:
        if self._flush_timer is not None:
            self.destroy_timer(self._flush_timer)
            self._flush_timer = None
        if period > 0:
            self._flush_timer = self.create_timer(period, self._flush, clock=self._wall)

    def _apply(self, config: RecorderConfig) -> None:
        """A live parameter change (checked like at start-up by ConfigParameters)."""
        if config.flush_period != self.parameters.config.flush_period:
            self._start_flush_timer(config.flush_period)
        if self._discovery_timer is not None:
            self.destroy_timer(self._discovery_timer)
            self._discovery_timer = self.create_timer(config.discovery_period, self._discover,
                                                      clock=self._wall)

    def drain(self, spin_once: Callable[[float], None], quiet: float = 0.2, stop=lambda: False) -> None:
        """Keep executing callbacks (``spin_once(timeout)``) until no message came for ``quiet``
        s, ``drain_timeout`` s passed or ``stop()`` is true: what DDS already delivered ends up
        in the bag."""
        deadline = time.monotonic() + self.parameters.config.drain_timeout
        self._last_message = time.monotonic()
        while (self.context.ok() and not stop() and time.monotonic() < deadline
               and time.monotonic() - self._last_message < quiet):
            spin_once(quiet / 4)

    def close_bag(self) -> dict:
        """Write summary, indexes and metadata.yaml (idempotent); return the metadata."""
        was_open = not self._bag.closed
        info = self._bag.close()
        if was_open:
            text = (f"bag {self._bag.path} closed: {info['message_count']} messages on "
                    f"{len(info['topics_with_message_count'])} topics")
            if self._bag.remove_if_empty():     # stopped before any message came: no bag
                text = f"no message recorded: bag {self._bag.path} not kept"
            if self.context.ok():
                self.get_logger().info(text)
            else:  # after SIGINT/SIGTERM the context is gone: no /rosout
                print(f"[recorder] {text}", file=sys.stderr, flush=True)
        return info

    def destroy_node(self):
        self.close_bag()
        return super().destroy_node()


def _record(node: Recorder, stop: StopSignals) -> int:
    """Spin until SIGINT/SIGTERM, then drain: rclpy's own handler would shut the context down at
    once and lose the messages received but not yet taken from the subscriptions. After the first
    signal the recorder keeps taking messages until the topics are quiet (``drain_timeout``); a
    second signal skips the drain. The bag is closed by ``destroy_node``."""
    loop = ReceiveLoop([node])
    try:
        spin_until_stopped(node, stop, loop=loop)
        node.drain(loop.spin_once, stop=lambda: stop.count > 1)
    finally:
        loop.close()
    return 0


def main(args=None) -> int:
    """Record until SIGINT/SIGTERM, drain, close a complete bag; exit 0 (1: cannot start); both
    under SCHED_FIFO ``thread_priority`` (0: the default scheduler)."""
    return run_node(Recorder, args, "recorder", prioritised_spin(
        lambda node: node.parameters.config.thread_priority, _record))


if __name__ == "__main__":
    raise SystemExit(main())
