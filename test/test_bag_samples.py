"""Known test content for the recording tests, and the test publisher process.

- :func:`sample_message` fills every field of any ROS message type (nested messages, sequences,
  fixed arrays, strings, bytes, float32 values exactly representable) deterministically from a
  seed, so a test knows exactly what was published without recording it.
- Run as a script it is the publisher process of the recorder tests::

      python test/test_bag_samples.py --rounds 50

  Round k (k = 0 .. rounds-1) publishes /clock = (k + 1) ms first, then on each other contract
  topic i the message ``sample_message(type_i, seed(k, i))``. Reliable QoS with a history as
  deep as the number of rounds: no sample is overwritten before the subscriber acknowledged it,
  so nothing is dropped (a subscriber whose own history holds the rounds misses nothing). It
  waits for a subscriber on every topic before the first round, prints ``READY``, publishes,
  waits for all acknowledgements (Fast DDS acknowledges within its ~3 s heartbeat period) and
  prints ``DONE <rounds>``.

``python test/test_bag_samples.py bench 2000`` measures the recorder's throughput instead.

The tests here check the generator itself: the rclpy serializer and the independent ``rosbags``
CDR implementation decode its messages to the same content, and that content is what was set.
"""

from __future__ import annotations

import argparse
import sys
import time

import pytest
from rosidl_parser.definition import (AbstractSequence, AbstractString, AbstractWString, Array,
                                      BasicType, BoundedSequence, BoundedString, NamespacedType)

from smooth_constraint_control.contract import topics as contract

CLOCK_STEP_NS = 1_000_000
PUBLISHED_TOPICS = [t for t in contract.RECORDED_TOPICS if t != contract.CLOCK]


def seed(round_index: int, topic_index: int) -> int:
    return 1000 * round_index + 17 * topic_index + 3


def clock_ns(round_index: int) -> int:
    return (round_index + 1) * CLOCK_STEP_NS


def _import(namespaces, name):
    import importlib
    return getattr(importlib.import_module(".".join(namespaces)), name)


def _basic(type_name: str, s: int, k: int):
    if type_name in ("double", "float", "long double"):
        return ((7 * s + 3 * k) % 4000) * 0.25  # exact in float32 too
    if type_name == "boolean":
        return (s + k) % 2 == 0
    if type_name == "octet":  # < 128: rosbags' .msg parser reads ROS 2 `byte` as int8
        return bytes([(s + k) % 128])
    if type_name in ("uint8", "char"):
        return (s + k) % 256
    if type_name == "int8":
        return (s + k) % 128 - 64
    return (31 * s + k) % 30000  # fits every other integer type


def _value(slot, s: int, k: int):
    if isinstance(slot, BasicType):
        return _basic(slot.typename, s, k)
    if isinstance(slot, AbstractWString):
        return f"w{s}_{k}"
    if isinstance(slot, AbstractString):
        text = f"s{s}_{k}"
        return text[:slot.maximum_size] if isinstance(slot, BoundedString) else text
    if isinstance(slot, NamespacedType):
        return sample_message(_import(slot.namespaces, slot.name), s + 11 * k + 1)
    if isinstance(slot, Array):
        return [_value(slot.value_type, s, k + j) for j in range(slot.size)]
    if isinstance(slot, AbstractSequence):
        n = 2 if not isinstance(slot, BoundedSequence) else min(2, slot.maximum_size)
        return [_value(slot.value_type, s, k + j) for j in range(n)]
    raise TypeError(f"no sample value for {slot!r}")


def sample_message(cls_or_type, s: int):
    """A message of the class (or ``pkg/msg/Type``) with every field set from the seed ``s``."""
    cls = contract.message_class(cls_or_type) if isinstance(cls_or_type, str) else cls_or_type
    msg = cls()
    for k, (name, slot) in enumerate(zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES)):
        setattr(msg, name, _value(slot, s, k))
    return msg


def clock_message(round_index: int):
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock
    ns = clock_ns(round_index)
    return Clock(clock=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000))


def expected(topic: str, round_index: int, topic_list=PUBLISHED_TOPICS):
    """What the publisher sends on ``topic`` in round ``round_index``."""
    if topic == contract.CLOCK:
        return clock_message(round_index)
    return sample_message(contract.TOPIC_TYPES[topic], seed(round_index, topic_list.index(topic)))


# -- the publisher process ---------------------------------------------------------------------
def publisher_main(argv=None) -> int:
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=20)
    ap.add_argument("--period", type=float, default=0.0, help="sleep after each round [s]")
    ap.add_argument("--wait", type=float, default=30.0, help="max wait for subscribers [s]")
    args = ap.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node("bag_test_publisher")
    qos = QoSProfile(depth=args.rounds + 10, reliability=ReliabilityPolicy.RELIABLE,
                     history=HistoryPolicy.KEEP_LAST)
    pubs = {t: node.create_publisher(contract.message_class(contract.TOPIC_TYPES[t]), t, qos)
            for t in [contract.CLOCK, *PUBLISHED_TOPICS]}
    try:
        deadline = time.monotonic() + args.wait
        while any(p.get_subscription_count() == 0 for p in pubs.values()):
            if time.monotonic() > deadline:
                print("NO SUBSCRIBERS", flush=True)
                return 2
            time.sleep(0.02)
        time.sleep(0.2)  # let the subscriber's side of discovery settle too
        print("READY", flush=True)
        for k in range(args.rounds):
            pubs[contract.CLOCK].publish(clock_message(k))
            for t in PUBLISHED_TOPICS:
                pubs[t].publish(expected(t, k))
            if args.period:
                time.sleep(args.period)
        for p in pubs.values():
            p.wait_for_all_acked(Duration(seconds=10))
        print(f"DONE {args.rounds}", flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# -- recorder throughput benchmark (docs/recording.md) ------------------------------------------
def recorder_benchmark(rounds: int = 2000) -> None:
    """Start a recorder, publish ``rounds`` x 12 pre-serialized contract messages as fast as
    possible (publisher history deep enough to drop nothing), wait for all acknowledgements,
    SIGINT the recorder (it drains), and report what it wrote and how fast."""
    import os
    import random
    import signal
    import subprocess
    import tempfile
    from pathlib import Path

    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(101, 200)))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile
    from rclpy.serialization import serialize_message

    from smooth_constraint_control.recording import metadata

    bag = Path(tempfile.mkdtemp(prefix="recorder_bench_")) / "bag"
    rec = subprocess.Popen([sys.executable, "-m", "smooth_constraint_control.recording.recorder_node",
                            "--ros-args", "-p", f"output:={bag}", "-p", "qos_depth:=100000",
                            "-p", "drain_timeout:=30.0"],
                           start_new_session=True, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True)
    rclpy.init()
    node = rclpy.create_node("recorder_bench_publisher")
    try:
        tops = [contract.CLOCK, *PUBLISHED_TOPICS]
        pubs = {t: node.create_publisher(contract.message_class(contract.TOPIC_TYPES[t]), t,
                                         QoSProfile(depth=rounds + 10)) for t in tops}
        data = {t: serialize_message(expected(t, 1)) for t in tops}
        while any(p.get_subscription_count() == 0 for p in pubs.values()):
            time.sleep(0.05)
        time.sleep(0.5)
        t0 = time.monotonic()
        for _ in range(rounds):
            for t in tops:
                pubs[t].publish(data[t])
        t_pub = time.monotonic() - t0
        for p in pubs.values():
            p.wait_for_all_acked(Duration(seconds=60))
        os.killpg(rec.pid, signal.SIGINT)
        rec.communicate(timeout=120)
        t_end = time.monotonic() - t0
    finally:
        if rec.poll() is None:
            os.killpg(rec.pid, signal.SIGKILL)
        node.destroy_node()
        rclpy.try_shutdown()
    n = rounds * len(tops)
    got = metadata.read_metadata_yaml(bag)["message_count"]
    size = (bag / "bag_0.mcap").stat().st_size
    print(f"published {n} messages in {t_pub:.2f} s; recorder wrote {got} ({100 * got / n:.1f} %) "
          f"and exited {t_end:.2f} s after the first: {n / t_end:.0f} messages/s, "
          f"{size / 1e6:.1f} MB")


# -- tests of the generator ----------------------------------------------------------------------
@pytest.mark.parametrize("topic", list(contract.TOPIC_TYPES))
def test_sample_messages_serialize_identically_in_rclpy_and_rosbags(topic):
    from rclpy.serialization import deserialize_message, serialize_message
    from rosbags.typesys import Stores, get_typestore

    from smooth_constraint_control.recording.readers import to_plain

    type_name = contract.TOPIC_TYPES[topic]
    msg = expected(topic, 3)
    data = serialize_message(msg)
    back = deserialize_message(data, contract.message_class(type_name))
    assert to_plain(back) == to_plain(msg)
    store = get_typestore(Stores.ROS2_JAZZY)
    other = store.deserialize_cdr(data, type_name)  # an independent CDR implementation
    assert to_plain(other) == to_plain(msg)
    # (no byte comparison of a re-serialization: Fast CDR leaves alignment padding unset)
    assert to_plain(store.deserialize_cdr(store.serialize_cdr(other, type_name), type_name)) \
        == to_plain(msg)
    assert to_plain(expected(topic, 4)) != to_plain(msg)  # the content depends on the round


if __name__ == "__main__":
    if sys.argv[1:2] == ["bench"]:
        recorder_benchmark(int(sys.argv[2]) if len(sys.argv) > 2 else 2000)
        sys.exit(0)
    sys.exit(publisher_main())
