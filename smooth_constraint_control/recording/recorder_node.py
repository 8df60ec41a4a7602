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

import math
import signal
import sys
import time
from functools import partial
from pathlib import Path

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from . import metadata, writer
from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.node_support.lifecycle import Param, declare_parameters
from smooth_constraint_control.contract.topics import RECORDED_TOPICS, message_class, message_type

RELIABILITIES = {"reliable": ReliabilityPolicy.RELIABLE,
                 "best_effort": ReliabilityPolicy.BEST_EFFORT}

PARAMS = [
    Param("output", "", "Bag folder to create (must not exist or be empty); empty = "
          "./rosbag2_YYYY_MM_DD-HH_MM_SS like `ros2 bag record`", read_only=True),
    Param("topics", list(RECORDED_TOPICS), "Topics to record; contract topics have known types, "
          "others are subscribed when they appear in the graph", read_only=True),
    Param("storage_id", metadata.STORAGE_ID, "Storage format; only 'mcap'", read_only=True),
    Param("compression", "none", "MCAP chunk compression: none, zstd or lz4", read_only=True),
    Param("chunk_size", 262144, "MCAP chunk size [bytes]; a chunk is written when it is full",
          min=writer.MIN_CHUNK_SIZE, max=1 << 30, read_only=True),
    Param("flush_period", 0.5, "Wall-clock period [s] at which the open chunk is written even if "
          "not full (bounds what a SIGKILL loses); 0 = only full chunks", min=0.0, max=3600.0),
    Param("qos_depth", 1000, "History depth of each subscription (reliable: nothing is dropped "
          "while the recorder keeps up)", min=1, max=1000000, read_only=True),
    Param("qos_reliability", "reliable", "Subscription reliability: reliable or best_effort "
          "(a reliable subscription does not match best-effort publishers)", read_only=True),
    Param("drain_timeout", 2.0, "After SIGINT/SIGTERM: max time [s] to keep writing messages "
          "already received (stops earlier once the topics are quiet for 0.2 s)",
          min=0.0, max=3600.0),
    Param("discovery_period", 1.0, "Wall-clock period [s] of the graph look-up for listed "
          "topics whose type is not in the contract", min=0.05, max=3600.0),
]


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


def validate(values: dict) -> None:
    """ConfigError naming the parameter for a value the recorder cannot use."""
    if values["storage_id"] != metadata.STORAGE_ID:
        raise ConfigError(f"storage_id {values['storage_id']!r}: only 'mcap' is supported")
    if values["compression"] not in writer.COMPRESSIONS:
        raise ConfigError(f"compression {values['compression']!r}: use one of "
                          f"{sorted(writer.COMPRESSIONS)}")
    if values["qos_reliability"] not in RELIABILITIES:
        raise ConfigError(f"qos_reliability {values['qos_reliability']!r}: use one of "
                          f"{sorted(RELIABILITIES)}")
    topics = values["topics"]
    if not topics or not all(isinstance(t, str) and t.strip() for t in topics):
        raise ConfigError(f"topics {list(topics)!r}: give at least one non-empty topic name")
    if len(set(topics)) != len(topics):
        raise ConfigError(f"topics {list(topics)!r}: duplicate names")
    for key in ("flush_period", "discovery_period", "drain_timeout"):
        v = values[key]
        if not math.isfinite(v) or v < 0 or (key == "discovery_period" and v == 0):
            raise ConfigError(f"{key} {v!r}: must be finite and "
                              f"{'>' if key == 'discovery_period' else '>='} 0")


class Recorder(Node):
    """Records serialized messages of the listed topics into one bag until shut down."""

    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        self._params = declare_parameters(self, PARAMS)
        validate(self._params)
        output = Path(self._params["output"] or writer.default_bag_name())
        self._qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self._params["qos_depth"],
                               reliability=RELIABILITIES[self._params["qos_reliability"]],
                               durability=DurabilityPolicy.VOLATILE)
        self._bag = writer.BagWriter(output, chunk_size=self._params["chunk_size"],
                                     compression=self._params["compression"])
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._subs = {}
        self._last_message = time.monotonic()
        self._pending = []  # listed topics whose type is not known yet
        for topic in self._params["topics"]:
            type_name = message_type(topic)
            if type_name is None:
                self._pending.append(topic)
            else:
                self._subscribe(topic, type_name)
        self._flush_timer = None
        self._discovery_timer = None
        self._start_flush_timer(self._params["flush_period"])
        if self._pending:
            self._discovery_timer = self.create_timer(self._params["discovery_period"],
                                                      self._discover, clock=self._wall)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(
            f"recording {len(self._subs)} topics (+{len(self._pending)} awaiting discovery) to "
            f"{self._bag.path} (chunk {self._params['chunk_size']} B, flush every "
            f"{self._params['flush_period']} s, use_sim_time="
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

    def _on_set_parameters(self, params) -> SetParametersResult:
        values = dict(self._params)
        for p in params:
            if p.name in values:
                values[p.name] = p.value
        try:
            validate(values)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        for p in params:
            if p.name == "flush_period" and p.value != self._params["flush_period"]:
                self._start_flush_timer(p.value)
            if p.name == "discovery_period" and self._discovery_timer is not None:
                self.destroy_timer(self._discovery_timer)
                self._discovery_timer = self.create_timer(p.value, self._discover,
                                                          clock=self._wall)
        self._params = values
        return SetParametersResult(successful=True)

    def drain(self, executor, quiet: float = 0.2, stop=lambda: False) -> None:
        """Keep executing callbacks until no message came for ``quiet`` s, ``drain_timeout`` s
        passed or ``stop()`` is true: what DDS already delivered ends up in the bag."""
        deadline = time.monotonic() + self._params["drain_timeout"]
        self._last_message = time.monotonic()
        while (self.context.ok() and not stop() and time.monotonic() < deadline
               and time.monotonic() - self._last_message < quiet):
            executor.spin_once(timeout_sec=quiet / 4)

    def close_bag(self) -> dict:
        """Write summary, indexes and metadata.yaml (idempotent); return the metadata."""
        was_open = not self._bag.closed
        info = self._bag.close()
        if was_open:
            text = (f"bag {self._bag.path} closed: {info['message_count']} messages on "
                    f"{len(info['topics_with_message_count'])} topics")
            if self.context.ok():
                self.get_logger().info(text)
            else:  # after SIGINT/SIGTERM the context is gone: no /rosout
                print(f"[recorder] {text}", file=sys.stderr, flush=True)
        return info

    def destroy_node(self):
        self.close_bag()
        return super().destroy_node()


def main(args=None) -> int:
    """Spin until SIGINT/SIGTERM, then drain and close the bag; return the exit code.

    Not :func:`~smooth_constraint_control.node_support.lifecycle.run_node`: rclpy's own signal handler
    shuts the context down at once, which would lose the messages already received but not yet
    taken from the subscriptions. Here the first signal only ends the spin; the recorder then
    keeps taking messages until the topics are quiet (``drain_timeout``), closes the bag and
    exits 0. A second signal skips the drain.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signals = []

    def on_signal(signum, _frame):
        signals.append(signum)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    try:
        node = Recorder()
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        while not signals and node.context.ok():
            executor.spin_once(timeout_sec=0.1)
        node.drain(executor, stop=lambda: len(signals) > 1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        for s, handler in previous.items():
            signal.signal(s, handler)
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
