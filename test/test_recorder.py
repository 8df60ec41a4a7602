"""The recorder over ROS: a test publisher process with known content + the recorder process.

SIGINT / SIGTERM -> a complete bag that both readers read as exactly what was published;
SIGKILL -> a readable prefix without a corrupt message, which reindex turns into a complete
bag. Plus the parameter table against the contract and run-time parameter validation.
"""

from __future__ import annotations

import os
import re
import signal
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from conftest import SHARED, wait_for
from smooth_constraint_control.recording import metadata, readers, recovery
from smooth_constraint_control.contract import topics as contract
from test_bag_io import check_metadata
from test_bag_samples import PUBLISHED_TOPICS, clock_ns, expected

PY = sys.executable
SAMPLES = Path(__file__).with_name("test_bag_samples.py")
ALL = [contract.CLOCK, *PUBLISHED_TOPICS]


def start_recorder(spawn, bag, *params):
    args = ["output:=" + str(bag), "use_sim_time:=true", "flush_period:=0.1",
            "chunk_size:=8192", *params]
    cmd = [PY, "-m", "smooth_constraint_control.recording.recorder_node", "--ros-args"]
    for a in args:
        cmd += ["-p", a]
    return spawn(cmd)


def live_count(mcap: Path) -> int:
    return len(recovery.scan_mcap(mcap).messages) if mcap.exists() else 0


def decode_scanned(scan):
    """{topic: [plain message]} of a scan, decoded with mcap_ros2 from the embedded schemas."""
    from mcap_ros2.decoder import DecoderFactory
    factory, out = DecoderFactory(), {}
    for m in scan.messages:
        ch = scan.channels[m.channel_id]
        decode = factory.decoder_for(ch.message_encoding, scan.schemas[ch.schema_id])
        out.setdefault(ch.topic, []).append(readers.to_plain(decode(m.data)))
    return out


def assert_published_content(by_topic_plain, rounds_per_topic):
    for topic, n in rounds_per_topic.items():
        assert by_topic_plain[topic] == [readers.to_plain(expected(topic, k)) for k in range(n)], \
            topic


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_stop_signal_gives_a_complete_bag_equal_to_what_was_published(spawn, tmp_path, sig):
    rounds = 40
    bag = tmp_path / "run"
    mcap = bag / "run_0.mcap"
    rec = start_recorder(spawn, bag)
    pub = spawn([PY, str(SAMPLES), "--rounds", str(rounds)])
    out, _ = pub.communicate(timeout=120)
    assert pub.returncode == 0 and f"DONE {rounds}" in out, out
    total = rounds * len(ALL)
    # every message is acknowledged, i.e. in the recorder's subscriptions, maybe not yet in the
    # bag: the recorder must drain them before closing
    os.killpg(rec.pid, sig)
    log, _ = rec.communicate(timeout=30)
    assert rec.returncode == 0, log
    assert f"{total} messages" in log

    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run_0.mcap"]
    assert recovery.scan_mcap(mcap).complete
    with open(mcap, "rb") as f:  # summary and index present
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == total and summary.chunk_indexes
    for ch in summary.channels.values():
        offered = metadata.qos_from_yaml(ch.metadata["offered_qos_profiles"])
        assert offered and all(q.reliability == "reliable" for q in offered), ch.topic

    by_mcap = readers.read_mcap(bag)
    by_rosbags = readers.read_rosbags(bag)
    plain_mcap = readers.plain_by_topic(by_mcap)
    assert plain_mcap == readers.plain_by_topic(by_rosbags)  # same messages, order, times
    assert set(plain_mcap) == set(ALL)
    assert_published_content({t: [m for _, m in v] for t, v in plain_mcap.items()},
                             {t: rounds for t in ALL})
    # log time = receive time in sim time: on the /clock time line, never decreasing per topic
    for topic, items in by_mcap.items():
        times = [t for t, _ in items]
        assert times == sorted(times), topic
        assert 0 <= times[0] and times[-1] <= clock_ns(rounds - 1), topic
    assert max(t for items in by_mcap.values() for t, _ in items) >= clock_ns(0)
    check_metadata(bag, by_mcap)


def test_sigkill_leaves_a_clean_prefix_that_reindex_recovers(spawn, tmp_path):
    rounds = 600
    bag = tmp_path / "killed"
    mcap = bag / "killed_0.mcap"
    rec = start_recorder(spawn, bag, "chunk_size:=4096")
    spawn([PY, str(SAMPLES), "--rounds", str(rounds), "--period", "0.005"])
    assert wait_for(lambda: live_count(mcap) >= 100 * len(ALL), timeout=60), live_count(mcap)
    os.killpg(rec.pid, signal.SIGKILL)
    rec.wait(10)
    assert not (bag / "metadata.yaml").exists()

    scan = recovery.scan_mcap(mcap)
    assert not scan.complete and len(scan.messages) >= 100 * len(ALL)
    decoded = decode_scanned(scan)  # every message of the prefix decodes to what was sent
    assert_published_content(decoded, {t: len(v) for t, v in decoded.items()})

    report = recovery.reindex(bag)
    assert report.rewritten and not report.was_complete
    assert report.messages == len(scan.messages)
    assert report.topics == {t: len(v) for t, v in decoded.items()}
    by_mcap = readers.read_mcap(bag)
    plain = readers.plain_by_topic(by_mcap)
    assert plain == readers.plain_by_topic(readers.read_rosbags(bag))
    assert {t: [m for _, m in v] for t, v in plain.items()} == decoded
    check_metadata(bag, by_mcap)


def test_default_topics_are_the_design_contract():
    from smooth_constraint_control.recording.config import RecorderConfig
    assert RecorderConfig.spec("topics").default == list(contract.TOPIC_TYPES)
    design = SHARED / "DESIGN.md"
    if not design.exists():
        pytest.skip("DESIGN.md not available")
    rows = re.findall(r"^\| `(/[^`]+)` \| ([a-z_]+/msg/[A-Za-z0-9]+) \|", design.read_text(),
                      re.MULTILINE)
    assert len(rows) >= 11
    for topic, type_name in rows:
        assert contract.TOPIC_TYPES[topic] == type_name
    # beyond DESIGN.md's table: the sim's and the smoother's diagnostics, and the arm's links as
    # markers for a viewer of the bag (#31)
    assert set(contract.TOPIC_TYPES) - {t for t, _ in rows} == {
        "/sim_bridge/diagnostics", "/constraint_smoother/diagnostics", "/robot_markers"}


def test_parameters_are_validated_at_start_and_at_run_time(tmp_path):
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from smooth_constraint_control.contract.errors import ConfigError
    from smooth_constraint_control.recording.recorder_node import Recorder

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        for name, value, match in [("compression", "gzip", "compression"),
                                   ("storage_id", "sqlite3", "storage_id = 'sqlite3': one of mcap"),
                                   ("qos_reliability", "sometimes", "qos_reliability"),
                                   ("topics", ["/a", "/a"], "duplicate")]:
            with pytest.raises(ConfigError, match=match):
                Recorder(context=ctx, parameter_overrides=[
                    Parameter("output", value=str(tmp_path / name)),
                    Parameter(name, value=value)])
        node = Recorder(context=ctx, parameter_overrides=[
            Parameter("output", value=str(tmp_path / "ok"))])
        try:
            bad = node.set_parameters([Parameter("flush_period", value=float("nan"))])[0]
            assert not bad.successful and "flush_period" in bad.reason
            assert not node.set_parameters([Parameter("flush_period", value=-1.0)])[0].successful
            assert not node.set_parameters([Parameter("chunk_size", value=4096)])[0].successful
            assert not node.set_parameters([Parameter("output", value="x")])[0].successful
            good = node.set_parameters([Parameter("flush_period", value=0.25)])[0]
            assert good.successful
            assert node._flush_timer.timer_period_ns == 250_000_000
            assert node.set_parameters([Parameter("flush_period", value=0.0)])[0].successful
            assert node._flush_timer is None
        finally:
            node.destroy_node()
        assert not (tmp_path / "ok").exists()   # destroy_node closed the bag: no message, no bag
    finally:
        rclpy.shutdown(context=ctx)


def test_topic_outside_the_contract_is_recorded_once_it_appears(tmp_path):
    import time

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile
    from std_msgs.msg import String

    from smooth_constraint_control.recording.recorder_node import Recorder

    ctx = Context()
    rclpy.init(context=ctx)
    rec = pub_node = None
    try:
        rec = Recorder(context=ctx, parameter_overrides=[
            Parameter("output", value=str(tmp_path / "extra")),
            Parameter("topics", value=["/extra/chatter", contract.JOINT_STATES]),
            Parameter("discovery_period", value=0.1)])
        assert set(rec._subs) == {contract.JOINT_STATES}  # type of /extra/chatter unknown yet
        pub_node = rclpy.create_node("extra_publisher", context=ctx)
        pub = pub_node.create_publisher(String, "/extra/chatter", QoSProfile(depth=100))
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(rec)
        executor.add_node(pub_node)

        def spin_until(predicate, timeout):
            deadline = time.monotonic() + timeout
            while not predicate() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            return predicate()

        assert spin_until(lambda: pub.get_subscription_count() > 0, 30)
        for i in range(20):
            pub.publish(String(data=f"m{i}"))
            executor.spin_once(timeout_sec=0.01)
        assert spin_until(lambda: rec.bag.message_count == 20, 20), rec.bag.message_count
        executor.shutdown()
    finally:
        if rec is not None:
            rec.destroy_node()
        if pub_node is not None:
            pub_node.destroy_node()
        rclpy.shutdown(context=ctx)
    bag = tmp_path / "extra"
    got = readers.plain_by_topic(readers.read_rosbags(bag))
    assert [m for _, m in got["/extra/chatter"]] == [{"data": f"m{i}"} for i in range(20)]
    info = check_metadata(bag, readers.read_mcap(bag))
    assert [t["topic_metadata"]["type"] for t in info["topics_with_message_count"]] == \
        ["std_msgs/msg/String"]
