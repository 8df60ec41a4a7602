"""The recording package without a ROS graph (recording.writer, readers, metadata, recovery,
info): write a bag of every contract type, read it with two independent readers (mcap +
mcap_ros2, rosbags), check metadata.yaml against rosbag2's format, recover truncated files.
Messages are serialized by rclpy (the bytes a recorder receives)."""

from __future__ import annotations

import shutil

import pytest
import yaml
from mcap.reader import make_reader
from rclpy.serialization import serialize_message
from rosbags.typesys import Stores, get_typestore

from smooth_constraint_control.recording import definitions, metadata, readers, recovery, writer
from smooth_constraint_control.recording import info as bag_cli
from smooth_constraint_control.contract import topics as contract
from test_bag_samples import expected

TOPICS = list(contract.RECORDED_TOPICS)
QOS = (metadata.QosProfile(depth=100),)

# What rosbag2 Jazzy's YAML decoder (rosbag2_storage/yaml.hpp, version 9) reads from metadata.yaml.
TOP_KEYS = {"version", "storage_identifier", "duration", "starting_time", "message_count",
            "topics_with_message_count", "compression_format", "compression_mode",
            "relative_file_paths", "files", "custom_data", "ros_distro"}
TOPIC_KEYS = {"name", "type", "serialization_format", "offered_qos_profiles",
              "type_description_hash"}
QOS_KEYS = {"history", "depth", "reliability", "durability", "deadline", "lifespan",
            "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions"}
# rmw_qos_*_policy_to_str names (rmw/qos_string_conversions.h) plus "unknown"
POLICY_NAMES = {
    "history": {"system_default", "keep_last", "keep_all", "unknown"},
    "reliability": {"system_default", "reliable", "best_effort", "best_available", "unknown"},
    "durability": {"system_default", "transient_local", "volatile", "best_available", "unknown"},
    "liveliness": {"system_default", "automatic", "manual_by_topic", "best_available",
                   "unknown"},
}


def check_metadata(bag, messages_by_topic):
    """metadata.yaml has what rosbag2 needs, and its numbers agree with the messages read."""
    doc = yaml.safe_load((bag / "metadata.yaml").read_text())
    assert set(doc) == {"rosbag2_bagfile_information"}
    info = doc["rosbag2_bagfile_information"]
    assert TOP_KEYS <= set(info)
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert isinstance(info["ros_distro"], str) and isinstance(info["custom_data"], dict)
    assert info["relative_file_paths"] == [f"{bag.name}_0.mcap"]
    assert (bag / info["relative_file_paths"][0]).is_file()
    times = [t for items in messages_by_topic.values() for t, _ in items]
    n = len(times)
    assert info["message_count"] == n
    start, duration = (min(times), max(times) - min(times)) if times else (0, 0)
    assert info["starting_time"] == {"nanoseconds_since_epoch": start}
    assert info["duration"] == {"nanoseconds": duration}
    assert info["files"] == [{"path": info["relative_file_paths"][0],
                              "starting_time": {"nanoseconds_since_epoch": start},
                              "duration": {"nanoseconds": duration}, "message_count": n}]
    store = get_typestore(Stores.ROS2_JAZZY)
    counts = {}
    for entry in info["topics_with_message_count"]:
        md = entry["topic_metadata"]
        assert set(md) == TOPIC_KEYS
        assert md["serialization_format"] == "cdr"
        assert md["type"] == contract.TOPIC_TYPES.get(md["name"], md["type"])
        # the hash from the installed .json equals rosbags' own RIHS01 computation
        assert md["type_description_hash"] == store.hash_rihs01(md["type"])
        assert isinstance(md["offered_qos_profiles"], list)
        for q in md["offered_qos_profiles"]:
            assert set(q) == QOS_KEYS
            for policy, names in POLICY_NAMES.items():
                assert q[policy] in names
            for d in ("deadline", "lifespan", "liveliness_lease_duration"):
                assert set(q[d]) == {"sec", "nsec"}
        counts[md["name"]] = entry["message_count"]
    assert counts == {t: len(v) for t, v in messages_by_topic.items()}
    return info


def write_sample_bag(path, rounds=6, topics=TOPICS, flush_each_round=False, **kw):
    """Round k: every topic's expected(k) message at log time 1 s + k ms (so times are > 0)."""
    with writer.BagWriter(path, **kw) as w:
        for t in topics:
            w.add_topic(t, contract.TOPIC_TYPES[t], QOS)
        for k in range(rounds):
            for t in topics:
                w.write(t, 1_000_000_000 + k * 1_000_000, serialize_message(expected(t, k)))
            if flush_each_round:
                w.flush()
    return path


def expected_plain(topic, rounds):
    return [(1_000_000_000 + k * 1_000_000, readers.to_plain(expected(topic, k)))
            for k in range(rounds)]


@pytest.mark.parametrize("compression", ["none", "zstd", "lz4"])
def test_both_readers_give_the_written_messages(tmp_path, compression):
    bag = write_sample_bag(tmp_path / "run", rounds=5, compression=compression, chunk_size=2048)
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run_0.mcap"]
    by_mcap = readers.plain_by_topic(readers.read_mcap(bag))
    by_rosbags = readers.plain_by_topic(readers.read_rosbags(bag))
    assert by_mcap == by_rosbags
    assert set(by_mcap) == set(TOPICS)
    for t in TOPICS:
        assert by_mcap[t] == expected_plain(t, 5), t
    check_metadata(bag, by_mcap)


def test_mcap_layout_is_the_rosbag2_one(tmp_path):
    bag = write_sample_bag(tmp_path / "run", rounds=3)
    with open(bag / "run_0.mcap", "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == 3 * len(TOPICS)
        assert summary.chunk_indexes and all(ci.message_index_length > 0
                                             for ci in summary.chunk_indexes)
        store = get_typestore(Stores.ROS2_JAZZY)
        for ch in summary.channels.values():
            schema = summary.schemas[ch.schema_id]
            assert ch.message_encoding == "cdr" and schema.encoding == "ros2msg"
            assert schema.name == contract.TOPIC_TYPES[ch.topic]
            assert ch.metadata["topic_type_hash"] == store.hash_rihs01(schema.name)
            assert metadata.qos_from_yaml(ch.metadata["offered_qos_profiles"]) == list(QOS)
            # the embedded definition names every type the type store says it depends on
            ref, _ = store.generate_msgdef(schema.name, ros_version=2)
            deps = {line for line in ref.splitlines() if line.startswith("MSG: ")}
            text = schema.data.decode()
            assert {line for line in text.splitlines() if line.startswith("MSG: ")} == deps
        md = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert len(md) == 2  # at open (for a truncated file) and at close
        final = yaml.safe_load(md[-1].metadata["serialized_metadata"])
        assert final == metadata.read_metadata_yaml(bag)


def test_definition_is_the_installed_msg_file_with_dependencies():
    d = definitions.message_definition("sensor_msgs/msg/JointState")
    shares = definitions._share_dirs("sensor_msgs")
    if not shares:
        pytest.skip("no installed .msg files")
    root = (shares[0] / "msg" / "JointState.msg").read_text()
    assert d.text.startswith(root)
    sep = "\n" + "=" * 80 + "\nMSG: "
    assert d.text.count(sep) == 2
    assert sep + "std_msgs/Header\n" in d.text and sep + "builtin_interfaces/Time\n" in d.text
    with pytest.raises(metadata.BagError):
        definitions.message_definition("no_such_pkg/msg/Nothing")


def test_reindex_of_a_complete_bag_reproduces_its_metadata(tmp_path):
    bag = write_sample_bag(tmp_path / "run", rounds=4)
    original = metadata.read_metadata_yaml(bag)
    (bag / "metadata.yaml").unlink()
    report = recovery.reindex(bag)
    assert report.was_complete and not report.rewritten and report.messages == 4 * len(TOPICS)
    assert metadata.read_metadata_yaml(bag) == original
    assert bag_cli.main(["info", str(bag)]) == 0


def test_truncated_file_gives_a_clean_prefix_and_reindex_repairs_it(tmp_path):
    rounds = 12
    full = write_sample_bag(tmp_path / "full", rounds=rounds, topics=TOPICS[:5],
                            flush_each_round=True, chunk_size=1 << 20)
    data = (full / "full_0.mcap").read_bytes()
    reference = recovery.scan_mcap(full / "full_0.mcap")
    assert reference.complete and len(reference.messages) == rounds * 5
    ref = [(reference.channels[m.channel_id].topic, m.log_time, m.data)
           for m in reference.messages]
    seen = []
    for i, cut in enumerate(range(200, len(data), len(data) // 9)):
        bag = tmp_path / f"cut{i}"
        bag.mkdir()
        (bag / f"cut{i}_0.mcap").write_bytes(data[:cut])  # what a SIGKILL leaves on disk
        scan = recovery.scan_mcap(bag / f"cut{i}_0.mcap")
        assert not scan.complete and scan.error
        got = [(scan.channels[m.channel_id].topic, m.log_time, m.data) for m in scan.messages]
        assert got == ref[:len(got)]  # a prefix, no corrupt or partial message
        assert len(got) % 5 == 0  # whole rounds: each flushed chunk holds one round
        seen.append(len(got))
        if not got:   # nothing to recover: refused, the file left as it is (not an empty bag)
            with pytest.raises(metadata.BagError, match="nothing could be recovered"):
                recovery.reindex(bag)
            assert (bag / f"cut{i}_0.mcap").read_bytes() == data[:cut]
            assert not (bag / "metadata.yaml").exists()
            continue
        report = recovery.reindex(bag)
        assert report.rewritten and not report.was_complete and report.messages == len(got)
        assert (bag / f"cut{i}_0.mcap.truncated").read_bytes() == data[:cut]
        assert recovery.scan_mcap(bag / f"cut{i}_0.mcap").complete
        with open(bag / f"cut{i}_0.mcap", "rb") as f:
            md = [m for m in make_reader(f).iter_metadata() if m.name == "rosbag2"]
        assert [yaml.safe_load(m.metadata["serialized_metadata"]) for m in md] == \
            [metadata.read_metadata_yaml(bag)]
        by_mcap = readers.plain_by_topic(readers.read_mcap(bag))
        assert by_mcap == readers.plain_by_topic(readers.read_rosbags(bag))
        for t, items in by_mcap.items():
            assert items == expected_plain(t, len(items))
        check_metadata(bag, by_mcap)
    assert seen == sorted(seen) and seen[-1] > seen[0]


def test_writer_refuses_bad_use(tmp_path):
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "x").write_text("x")
    with pytest.raises(metadata.BagError, match="not an empty folder"):
        writer.BagWriter(tmp_path / "busy")
    with pytest.raises(metadata.BagError, match="chunk_size"):
        writer.BagWriter(tmp_path / "a", chunk_size=10)
    with pytest.raises(metadata.BagError, match="compression"):
        writer.BagWriter(tmp_path / "b", compression="gzip")
    w = writer.BagWriter(tmp_path / "c")
    with pytest.raises(metadata.BagError, match="before add_topic"):
        w.write("/joint_states", 0, b"\x00\x01\x00\x00")
    w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    with pytest.raises(metadata.BagError, match="negative"):
        w.write("/joint_states", -1, b"\x00\x01\x00\x00")
    info = w.close()
    assert info["message_count"] == 0 and w.close() == info
    with pytest.raises(metadata.BagError, match="closed"):
        w.write("/joint_states", 0, b"")
    check_metadata(tmp_path / "c", {"/joint_states": []})


def test_a_bag_without_a_message_is_not_kept(tmp_path):
    """remove_if_empty (the recorder's close): no message, no bag (the folder too, if the writer
    made it; a user's empty folder stays empty); one message, the bag as closed."""
    made = writer.BagWriter(tmp_path / "runs" / "a")
    made.add_topic("/joint_states", "sensor_msgs/msg/JointState")     # a topic, no message
    assert made.remove_if_empty() and not (tmp_path / "runs" / "a").exists()
    assert (tmp_path / "runs").is_dir()                                # only the bag's folder
    (tmp_path / "mine").mkdir()
    assert writer.BagWriter(tmp_path / "mine").remove_if_empty()
    assert (tmp_path / "mine").is_dir() and not any((tmp_path / "mine").iterdir())
    kept = writer.BagWriter(tmp_path / "b")
    kept.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    kept.write("/clock", 5, b"\x00\x01\x00\x00" + bytes(8))
    assert not kept.remove_if_empty()
    assert metadata.read_metadata_yaml(tmp_path / "b")["message_count"] == 1


def test_qos_yaml_round_trip_and_bad_input():
    q = (metadata.QosProfile("keep_all", 0, "best_effort", "transient_local", (1, 2), (3, 4),
                           "manual_by_topic", metadata.INFINITE_DURATION, True),)
    assert tuple(metadata.qos_from_yaml(metadata.qos_to_yaml(q))) == q
    assert metadata.qos_to_yaml(()) == "" and metadata.qos_from_yaml("") == []
    assert metadata.qos_from_yaml("{not: [a, list") == []


def test_reindex_needs_one_mcap(tmp_path):
    with pytest.raises(metadata.BagError, match="exactly one"):
        recovery.reindex(tmp_path)
    assert bag_cli.main(["reindex", str(tmp_path)]) == 1


def test_copy_of_a_bag_folder_is_read_the_same(tmp_path):
    """Readers use metadata.yaml's relative paths: a moved bag still reads."""
    bag = write_sample_bag(tmp_path / "run", rounds=2)
    moved = shutil.copytree(bag, tmp_path / "elsewhere" / "run")
    assert readers.plain_by_topic(readers.read_rosbags(moved)) == \
        readers.plain_by_topic(readers.read_mcap(bag))
