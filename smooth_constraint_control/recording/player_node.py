"""``bag_player``: publish a bag's messages again, serialized, with ``/clock`` (sim-time replay).

For users without rosbag2 and for the replay tests. Messages are read with
:func:`~smooth_constraint_control.recording.readers.iter_raw` in log-time order and published as the raw
CDR bytes (``Publisher.publish(bytes)`` on a publisher of the recorded type): no decode.

- Timing: ``rate`` > 0 replays at ``rate`` × recorded speed (message at log time t is published
  at wall time start + (t - t_first) / rate); ``rate`` = 0 publishes as fast as possible. Each
  publisher keeps a history as deep as its topic's message count, so no sample is overwritten
  before the subscribers acknowledged it; at the end the player waits for every acknowledgement
  (``ack_timeout``) and exits 0. A subscriber whose history is shorter than a burst can still
  miss messages (as with ``ros2 bag play``): give it a deep history.
- ``wait_for_subscribers`` > 0: before the first message, wait up to that many seconds for the
  subscribers ``wait_for_topics`` names: ``["any"]`` (the default) one subscriber on any replayed
  topic, ``["*"]`` one on every replayed topic, else one on each listed topic. The player says
  what it waits for, and what it got when the wait ends.
- ``/clock``: ``clock`` = ``auto`` replays the recorded ``/clock`` if the bag has it (exact sim
  times), else generates it; ``generated`` publishes ``/clock`` = the log time before the
  messages of each new log time (and drops the recorded ``/clock``); ``recorded`` replays the
  recorded topic only; ``none`` publishes no clock (a recorded ``/clock`` is dropped).
- Filter: ``topics`` lists what to replay (``["*"]`` = all). Remap with the usual ROS rules:
  ``--ros-args -r /joint_states:=/replay/joint_states``.
"""

from __future__ import annotations

import time
from pathlib import Path

from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.topics import CLOCK, message_class
from smooth_constraint_control.node_support.lifecycle import StopSignals, run_node
from smooth_constraint_control.node_support.parameters import ConfigParameters

from . import metadata, readers
from .recovery import check_bag
from .config import PlayerConfig

def _clock_msg(ns: int) -> Clock:
    return Clock(clock=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000))


def _check_bag(bag: str) -> None:
    if not bag:
        raise ConfigError("bag: give the bag folder to play (-p bag:=<folder>)")
    if not Path(bag).exists():
        raise ConfigError(f"bag {bag!r}: no such file or folder")


class BagPlayer(Node):
    """Publishes one bag once; :meth:`play` returns when done (or interrupted)."""

    def __init__(self, **kwargs):
        super().__init__("bag_player", **kwargs)
        self._p = ConfigParameters(self, PlayerConfig).config
        _check_bag(self._p.bag)
        self._bag = Path(self._p.bag)
        self._stop: StopSignals | None = None
        try:
            check_bag(self._bag)                   # damaged or truncated: not played at all
            in_bag = readers.bag_topics(self._bag)
        except metadata.BagError as exc:
            raise ConfigError(f"bag: {exc}") from None
        counts = self._counts()
        wanted = set(in_bag) if self._p.topics == ("*",) else set(self._p.topics)
        missing = sorted(wanted - set(in_bag))
        if missing:
            self.get_logger().warn(f"not in the bag, not replayed: {missing}")
        mode = self._p.clock
        if mode == "auto":
            mode = "recorded" if CLOCK in in_bag and CLOCK in wanted else "generated"
        self._clock_mode = mode
        if mode in ("generated", "none"):
            wanted.discard(CLOCK)
        self._topics = sorted(wanted & set(in_bag))
        self._pubs = {}
        for topic in self._topics:
            depth = max(self._p.qos_depth, counts.get(topic, 0) + 1)
            self._pubs[topic] = self.create_publisher(message_class(in_bag[topic]), topic,
                                                      self._qos(depth))
        self._clock_pub = None
        if mode == "generated":
            self._clock_pub = self.create_publisher(
                Clock, CLOCK, self._qos(max(self._p.qos_depth, sum(counts.values()) + 1)))
        self.get_logger().info(f"playing {self._bag}: {len(self._topics)} topics, rate "
                               f"{self._p.rate}, clock {mode}")

    @staticmethod
    def _qos(depth: int) -> QoSProfile:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)

    def _counts(self) -> dict[str, int]:
        try:
            info = metadata.read_metadata_yaml(self._bag)
            return {t["topic_metadata"]["name"]: int(t["message_count"])
                    for t in info["topics_with_message_count"]}
        except metadata.BagError:
            return {}

    def _all_publishers(self):
        return list(self._pubs.values()) + ([self._clock_pub] if self._clock_pub else [])

    def _awaited(self) -> dict:
        """{topic: publisher} whose subscribers the wait is for (every replayed one for "any" and
        "*"; a listed topic not replayed is reported and not waited for)."""
        pubs = dict(self._pubs)
        if self._clock_pub is not None:
            pubs[CLOCK] = self._clock_pub
        wanted = self._p.wait_for_topics
        if wanted in (("any",), ("*",)):
            return pubs
        missing = sorted(set(wanted) - set(pubs))
        if missing:
            self.get_logger().warn(f"wait_for_topics: not replayed, not waited for: {missing}")
        return {t: p for t, p in pubs.items() if t in wanted}

    def _wait_for_subscribers(self, timeout: float) -> None:
        pubs = self._awaited()
        any_one = self._p.wait_for_topics == ("any",)
        what = "a subscriber on any replayed topic" if any_one else \
            f"a subscriber on each of {sorted(pubs)}"
        self.get_logger().info(f"waiting up to {timeout:g} s for {what}")
        deadline = time.monotonic() + timeout
        while self._running() and pubs:
            heard = [t for t, p in pubs.items() if p.get_subscription_count() > 0]
            if (heard and any_one) or len(heard) == len(pubs):
                self.get_logger().info(f"subscribed: {sorted(heard)}; playing")
                return
            if time.monotonic() > deadline:
                lonely = sorted(set(pubs) - set(heard))
                self.get_logger().warn(f"no subscriber after {timeout:g} s on {lonely}; playing")
                return
            time.sleep(0.02)

    def _sleep_until(self, target: float) -> None:
        while self._running():
            left = target - time.monotonic()
            if left <= 0:
                return
            time.sleep(min(left, 0.05))

    def _running(self) -> bool:
        return self.context.ok() and not (self._stop is not None and self._stop.requested.is_set())

    def play(self, stop: StopSignals | None = None) -> int:
        """Publish everything; return the exit code (0: done or interrupted by ``stop``)."""
        self._stop = stop
        if self._p.wait_for_subscribers > 0:
            self._wait_for_subscribers(self._p.wait_for_subscribers)
        rate = self._p.rate
        start_wall = time.monotonic()
        first = None
        last_clock = -1
        n = 0
        for msg in readers.iter_raw(self._bag, self._topics):
            if not self._running():
                return 0
            if first is None:
                first = msg.log_time
            if rate > 0:
                self._sleep_until(start_wall + (msg.log_time - first) * 1e-9 / rate)
            if self._clock_pub is not None and msg.log_time > last_clock:
                self._clock_pub.publish(_clock_msg(msg.log_time))
                last_clock = msg.log_time
            self._pubs[msg.topic].publish(msg.data)
            n += 1
        for pub in self._all_publishers():
            if self._running() and not pub.wait_for_all_acked(
                    Duration(seconds=self._p.ack_timeout)):
                self.get_logger().warn(f"{pub.topic_name}: not every subscriber acknowledged")
        self.get_logger().info(f"played {n} messages")
        return 0


def main(args=None) -> int:
    """Play the bag once; exit 0 when done or stopped (1: cannot start)."""
    return run_node(BagPlayer, args, "bag_player", lambda node, stop: node.play(stop))


if __name__ == "__main__":
    raise SystemExit(main())
