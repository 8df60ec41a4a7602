"""rosbag2 bags with MCAP storage, without ROS: write, read (two readers), recover, reindex.

Imports no rclpy and no message package, so it runs in plain Python (tests, analysis scripts).
The recorder and the player are thin nodes over it.

Layout written (what rosbag2 Jazzy's recorder with ``--storage mcap`` writes, see
``rosbag2_storage_mcap/src/mcap_storage.cpp`` and ``rosbag2_storage/yaml.hpp``)::

    <bag>/metadata.yaml      rosbag2_bagfile_information, version 9
    <bag>/<bag>_0.mcap       profile "ros2"; one Schema per type (encoding "ros2msg", the .msg text
                             with every dependency appended after a line of 80 "=" and
                             "MSG: pkg/Type"); one Channel per topic (message encoding "cdr",
                             metadata "offered_qos_profiles" = YAML string, "topic_type_hash" =
                             RIHS01); Message log_time = receive time, publish_time = send time;
                             a Metadata record "rosbag2" {"serialized_metadata": <the metadata as
                             YAML>} written at open and again at close; chunk index, message
                             index, statistics and summary offsets at close.

Robustness: the file is written without a user-space buffer, so every completed chunk is in
the kernel (and survives SIGKILL of the writer) as soon as it is written; :meth:`BagWriter.flush`
closes the open chunk early (the recorder calls it periodically). A file that lost its end
(SIGKILL, power cut) has a readable prefix of complete chunks: :func:`scan_mcap` reads it,
:func:`reindex` rewrites a complete MCAP from it and regenerates ``metadata.yaml``
(CLI: ``python -m smooth_constraint_control.recording.bag_io reindex <bag>``).

Reading: :func:`read_mcap` (``mcap`` + ``mcap_ros2`` decoders, using the definitions embedded in
the file) and :func:`read_rosbags` (``rosbags`` AnyReader, also from the embedded definitions)
both give ``{topic: [(log_time_ns, message), ...]}`` in log-time order; :func:`to_plain` turns
messages of either reader (and rclpy messages) into nested dicts/lists so they can be compared.
"""

from __future__ import annotations

import argparse
import array
import dataclasses
import datetime as _dt
import json
import os
import re
import sys
from dataclasses import dataclass, field
from functools import lru_cache
from importlib.metadata import PackageNotFoundError, version as _pkg_version
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, Sequence

import yaml
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from smooth_constraint_control.contract.topics import split_type

METADATA_VERSION = 9  # what rosbag2 Jazzy (0.26) writes; QoS as a list with policy names
STORAGE_ID = "mcap"
SERIALIZATION_FORMAT = "cdr"
SCHEMA_ENCODING = "ros2msg"
PROFILE = "ros2"
DEFINITION_SEPARATOR = "=" * 80
COMPRESSIONS = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD,
                "lz4": CompressionType.LZ4}
MIN_CHUNK_SIZE = 1024

try:
    _LIBRARY = f"smooth_constraint_control.recording.bag_io (mcap-python {_pkg_version('mcap')})"
except PackageNotFoundError:  # pragma: no cover
    _LIBRARY = "smooth_constraint_control.recording.bag_io"


class BagError(RuntimeError):
    """A bag that cannot be written or read; the text names the file and the reason."""


# -- message definitions ---------------------------------------------------------------------------
_PRIMITIVES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
                         "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"})
# A field's type at the start of a line ("geometry_msgs/Point[] points"), as rosbag2 parses it.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")


@dataclass(frozen=True)
class MessageDefinition:
    """A type's full definition as embedded in a bag, and its RIHS01 type hash ("" if unknown)."""

    type_name: str
    encoding: str
    text: str
    type_hash: str


def _share_dirs(package: str) -> list[Path]:
    """Where ``share/<package>`` may be: AMENT_PREFIX_PATH (a sourced ROS install), this Python's
    prefix (the pip wheels install interface files under ``<venv>/share``)."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes += [sys.prefix, sys.base_prefix]
    seen, out = set(), []
    for prefix in prefixes:
        d = Path(prefix) / "share" / package
        if d not in seen and d.is_dir():
            seen.add(d)
            out.append(d)
    return out


def _interface_file(package: str, name: str, suffix: str) -> Path | None:
    for share in _share_dirs(package):
        candidate = share / "msg" / f"{name}{suffix}"
        if candidate.is_file():
            return candidate
    return None


def _msg_dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for m in _FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in _PRIMITIVES:
            continue
        deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)


def _short(type_name: str) -> str:
    pkg, _, name = split_type(type_name)
    return f"{pkg}/{name}"


def _full_text_from_share(type_name: str) -> str | None:
    """rosbag2's LocalMessageDefinitionSource: the root .msg, then each dependency not yet seen
    (depth first, sorted), each after ``\\n`` + 80 "=" + ``\\nMSG: pkg/Type\\n``."""
    seen: set[str] = set()

    def text_of(short: str) -> str:
        pkg, _, name = split_type(short)
        path = _interface_file(pkg, name, ".msg")
        if path is None:
            raise FileNotFoundError(short)
        return path.read_text()

    def append(short: str, depth: int) -> str:
        if depth <= 0:
            raise RecursionError(type_name)
        text = text_of(short)
        out = text
        for dep in _msg_dependencies(text, split_type(short)[0]):
            dep = _short(dep)
            if dep not in seen:
                seen.add(dep)
                out += f"\n{DEFINITION_SEPARATOR}\nMSG: {dep}\n" + append(dep, depth - 1)
        return out

    try:
        return append(_short(type_name), 50)
    except (FileNotFoundError, RecursionError, ValueError):
        return None


def _hash_from_share(type_name: str) -> str | None:
    pkg, _, name = split_type(type_name)
    path = _interface_file(pkg, name, ".json")
    if path is None:
        return None
    try:
        doc = json.loads(path.read_text())
        full = f"{pkg}/msg/{name}"
        for entry in doc.get("type_hashes", []):
            if entry.get("type_name") == full:
                return entry["hash_string"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return None


@lru_cache(maxsize=1)
def _typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


@lru_cache(maxsize=None)
def message_definition(type_name: str) -> MessageDefinition:
    """The definition rosbag2 would embed for ``pkg/msg/Type``.

    Source, in order: the installed ``share/<pkg>/msg/*.msg`` files (exactly what rosbag2
    embeds, comments included) and ``*.json`` (type hash); else the ``rosbags`` Jazzy type store
    (definition regenerated without comments, hash computed). BagError if neither knows it.
    """
    pkg, _, name = split_type(type_name)
    full = f"{pkg}/msg/{name}"
    text = _full_text_from_share(full)
    type_hash = _hash_from_share(full)
    if text is None or type_hash is None:
        store = _typestore()
        try:
            if text is None:
                text, _ = store.generate_msgdef(full, ros_version=2)
            if type_hash is None:
                type_hash = store.hash_rihs01(full)
        except Exception as exc:  # rosbags raises its own TypesysError subclasses
            raise BagError(f"no message definition found for {full}: {exc}") from exc
    return MessageDefinition(full, SCHEMA_ENCODING, text, type_hash)


# -- QoS in rosbag2's metadata format --------------------------------------------------------------
INFINITE_DURATION = (9223372036, 854775807)  # RMW_DURATION_INFINITE as rmw_time_t


@dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile, in rosbag2 metadata version 9 terms (policy names, lower case)."""

    history: str = "keep_last"
    depth: int = 0
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline: tuple[int, int] = (0, 0)
    lifespan: tuple[int, int] = (0, 0)
    liveliness: str = "automatic"
    liveliness_lease_duration: tuple[int, int] = (0, 0)
    avoid_ros_namespace_conventions: bool = False

    def to_dict(self) -> dict[str, Any]:
        def t(v):
            return {"sec": int(v[0]), "nsec": int(v[1])}
        return {"history": self.history, "depth": int(self.depth),
                "reliability": self.reliability, "durability": self.durability,
                "deadline": t(self.deadline), "lifespan": t(self.lifespan),
                "liveliness": self.liveliness,
                "liveliness_lease_duration": t(self.liveliness_lease_duration),
                "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "QosProfile":
        def t(v):
            return (int(v["sec"]), int(v["nsec"]))
        return cls(str(d["history"]), int(d["depth"]), str(d["reliability"]),
                   str(d["durability"]), t(d["deadline"]), t(d["lifespan"]),
                   str(d["liveliness"]), t(d["liveliness_lease_duration"]),
                   bool(d["avoid_ros_namespace_conventions"]))


def qos_to_yaml(profiles: Sequence[QosProfile]) -> str:
    """The string rosbag2 stores in an MCAP channel's ``offered_qos_profiles`` ("" for none)."""
    if not profiles:
        return ""
    return yaml.safe_dump([p.to_dict() for p in profiles], sort_keys=False).strip()


def qos_from_yaml(text: str) -> list[QosProfile]:
    """Inverse of :func:`qos_to_yaml`; [] for an empty or unparsable string."""
    try:
        doc = yaml.safe_load(text) if text else None
        return [QosProfile.from_dict(d) for d in doc] if isinstance(doc, list) else []
    except (yaml.YAMLError, KeyError, TypeError, ValueError):
        return []


# -- metadata.yaml ---------------------------------------------------------------------------------
@dataclass
class TopicRecord:
    """What the metadata says about one topic."""

    name: str
    type_name: str
    offered_qos: tuple[QosProfile, ...] = ()
    type_hash: str = ""
    message_count: int = 0


def build_metadata(relative_file: str, topics: Iterable[TopicRecord], start_ns: int, end_ns: int,
                   ros_distro: str = "", custom_data: Mapping[str, str] | None = None) -> dict:
    """The ``rosbag2_bagfile_information`` mapping (version 9) of a single-file MCAP bag.

    Fields and their types follow rosbag2_storage's YAML decoder (``yaml.hpp``): every field it
    requires for version 9 is present (``type_description_hash`` since 7, ``files`` since 5,
    ``custom_data`` since 6, ``ros_distro`` since 8, ``offered_qos_profiles`` as a list since 9).
    """
    topics = list(topics)
    count = sum(t.message_count for t in topics)
    start = int(start_ns) if count else 0
    duration = max(0, int(end_ns) - int(start_ns)) if count else 0
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_ID,
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.type_name,
                                "serialization_format": SERIALIZATION_FORMAT,
                                "offered_qos_profiles": [q.to_dict() for q in t.offered_qos],
                                "type_description_hash": t.type_hash},
             "message_count": int(t.message_count)}
            for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [relative_file],
        "files": [{"path": relative_file, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": count}],
        "custom_data": dict(custom_data or {}),
        "ros_distro": ros_distro or os.environ.get("ROS_DISTRO", "jazzy"),
    }


def write_metadata_yaml(bag_dir: Path, info: Mapping) -> Path:
    """Write ``metadata.yaml`` atomically (temp file + rename)."""
    path = Path(bag_dir) / "metadata.yaml"
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": dict(info)}, sort_keys=False))
    tmp.replace(path)
    return path


def read_metadata_yaml(bag_dir: Path) -> dict:
    path = Path(bag_dir) / "metadata.yaml"
    try:
        return yaml.safe_load(path.read_text())["rosbag2_bagfile_information"]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise BagError(f"{path}: not a rosbag2 metadata file ({exc})") from exc


# -- writing ---------------------------------------------------------------------------------------
class _DirectFile:
    """A write-only file without a user-space buffer: each ``write`` is an ``os.write``, so what the
    MCAP writer has written is in the kernel immediately and survives SIGKILL of the process."""

    def __init__(self, path: Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._pos = 0

    def write(self, data) -> int:
        view = memoryview(data).cast("B")
        done = 0
        while done < len(view):
            done += os.write(self._fd, view[done:])
        self._pos += done
        return done

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def fsync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def default_bag_name(now: _dt.datetime | None = None) -> str:
    """``rosbag2_YYYY_MM_DD-HH_MM_SS`` (the name ``ros2 bag record`` picks), local time."""
    return (now or _dt.datetime.now()).strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


class BagWriter:
    """Writes one rosbag2 bag folder with MCAP storage from serialized (CDR) messages.

    Topics are registered with :meth:`add_topic` (schema + channel), messages appended with
    :meth:`write` (bytes as received, never decoded), :meth:`close` writes the summary, indexes
    and ``metadata.yaml``. Not thread-safe (the recorder calls it from one executor thread).
    """

    def __init__(self, bag_dir: Path | str, *, chunk_size: int = 256 * 1024,
                 compression: str = "none", custom_data: Mapping[str, str] | None = None):
        self.path = Path(bag_dir)
        if int(chunk_size) < MIN_CHUNK_SIZE:
            raise BagError(f"chunk_size {chunk_size} < {MIN_CHUNK_SIZE} bytes")
        if compression not in COMPRESSIONS:
            raise BagError(f"compression {compression!r}: use one of {sorted(COMPRESSIONS)}")
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagError(f"{self.path} exists and is not an empty folder; not overwriting")
        self.path.mkdir(parents=True, exist_ok=True)
        self.relative_file = f"{self.path.name}_0.mcap"
        self.mcap_path = self.path / self.relative_file
        self._custom = dict(custom_data or {})
        self._file = _DirectFile(self.mcap_path)
        self._writer = Writer(self._file, chunk_size=int(chunk_size),
                              compression=COMPRESSIONS[compression])
        self._writer.start(profile=PROFILE, library=_LIBRARY)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._topics: dict[str, TopicRecord] = {}
        self._start = None
        self._end = 0
        self._closed = False
        self._write_rosbag2_metadata()  # so a prefix has the metadata version (see module doc)
        self._writer.flush()

    # -- state
    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self._topics.values())

    def topic_counts(self) -> dict[str, int]:
        return {name: t.message_count for name, t in self._topics.items()}

    def has_topic(self, topic: str) -> bool:
        return topic in self._channels

    def metadata(self) -> dict:
        return build_metadata(self.relative_file, self._topics.values(), self._start or 0,
                              self._end, custom_data=self._custom)

    # -- writing
    def add_topic(self, topic: str, type_name: str,
                  offered_qos: Sequence[QosProfile] = ()) -> None:
        """Register ``topic`` (once) with its type's full definition and the offered QoS."""
        self._check_open()
        if topic in self._channels:
            return
        definition = message_definition(type_name)
        schema_id = self._schemas.get(definition.type_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(definition.type_name, definition.encoding,
                                                     definition.text.encode())
            self._schemas[definition.type_name] = schema_id
        qos = tuple(offered_qos)
        self._channels[topic] = self._writer.register_channel(
            topic, SERIALIZATION_FORMAT, schema_id,
            {"offered_qos_profiles": qos_to_yaml(qos), "topic_type_hash": definition.type_hash})
        self._topics[topic] = TopicRecord(topic, definition.type_name, qos, definition.type_hash)

    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None,
              sequence: int = 0) -> None:
        """Append one serialized message; ``topic`` must have been added."""
        self._check_open()
        channel = self._channels.get(topic)
        if channel is None:
            raise BagError(f"{topic}: write before add_topic")
        log_time_ns = int(log_time_ns)
        if log_time_ns < 0:
            raise BagError(f"{topic}: negative log time {log_time_ns}")
        self._writer.add_message(channel, log_time_ns, bytes(data),
                                 int(log_time_ns if publish_time_ns is None else publish_time_ns),
                                 int(sequence) & 0xFFFFFFFF)
        self._topics[topic].message_count += 1
        self._start = log_time_ns if self._start is None else min(self._start, log_time_ns)
        self._end = max(self._end, log_time_ns)

    def flush(self) -> None:
        """Close the open chunk (if it holds a message) and hand everything to the kernel."""
        if not self._closed:
            self._writer.flush()

    def close(self) -> dict:
        """Finish the MCAP (final "rosbag2" metadata record, indexes, summary, footer) and write
        ``metadata.yaml``; return the metadata. Idempotent."""
        if self._closed:
            return self.metadata()
        self._write_rosbag2_metadata()
        self._writer.finish()
        self._file.fsync()
        self._file.close()
        self._closed = True
        info = self.metadata()
        write_metadata_yaml(self.path, info)
        return info

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _write_rosbag2_metadata(self) -> None:
        text = yaml.safe_dump(self.metadata(), sort_keys=False)
        self._writer.add_metadata("rosbag2", {"serialized_metadata": text})

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"{self.path}: bag already closed")


# -- reading ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RawMessage:
    """One serialized message of a bag."""

    topic: str
    type_name: str
    log_time: int
    publish_time: int
    data: bytes


def mcap_files(bag_dir: Path | str) -> list[Path]:
    """The bag's storage files: from ``metadata.yaml`` if present, else every ``*.mcap``."""
    bag = Path(bag_dir)
    if bag.is_file():
        return [bag]
    if (bag / "metadata.yaml").exists():
        info = read_metadata_yaml(bag)
        return [bag / p for p in info["relative_file_paths"]]
    files = sorted(bag.glob("*.mcap"))
    if not files:
        raise BagError(f"{bag}: no metadata.yaml and no .mcap file")
    return files


def iter_raw(bag_dir: Path | str, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
    """Serialized messages of the bag in log-time order (ties: file order), optionally filtered."""
    from mcap.reader import make_reader
    wanted = None if topics is None else list(topics)
    for path in mcap_files(bag_dir):
        with open(path, "rb") as f:
            reader = make_reader(f)
            for schema, channel, message in reader.iter_messages(topics=wanted,
                                                                 log_time_order=True):
                yield RawMessage(channel.topic, schema.name if schema else "", message.log_time,
                                 message.publish_time, bytes(message.data))


def bag_topics(bag_dir: Path | str) -> dict[str, str]:
    """{topic: type} of the bag, from its MCAP summary (or a scan of a truncated file)."""
    from mcap.reader import make_reader
    out = {}
    for path in mcap_files(bag_dir):
        with open(path, "rb") as f:
            try:
                found = make_reader(f).get_summary()
            except Exception:  # noqa: BLE001 - no or damaged summary: scan instead
                found = None
        if found is None:
            found = scan_mcap(path)
        for ch in found.channels.values():
            schema = found.schemas.get(ch.schema_id)
            out[ch.topic] = schema.name if schema else ""
    return out


def read_mcap(bag_dir: Path | str, topics: Iterable[str] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """{topic: [(log_time_ns, message)]} decoded by ``mcap_ros2`` from the embedded definitions
    (only ``topics`` if given)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out: dict[str, list[tuple[int, Any]]] = {}
    wanted = None if topics is None else list(topics)
    for path in mcap_files(bag_dir):
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _, channel, message, decoded in reader.iter_decoded_messages(
                    topics=wanted, log_time_order=True):
                out.setdefault(channel.topic, []).append((message.log_time, decoded))
    return out


def read_rosbags(bag_dir: Path | str, topics: Iterable[str] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """{topic: [(log_time_ns, message)]} decoded by ``rosbags`` (AnyReader: metadata.yaml, then
    the definitions embedded in the bag; the Jazzy type store only for types it lacks; only
    ``topics`` if given)."""
    from rosbags.highlevel import AnyReader
    out: dict[str, list[tuple[int, Any]]] = {}
    wanted = None if topics is None else set(topics)
    with AnyReader([Path(bag_dir)], default_typestore=_typestore()) as reader:
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not connections:  # rosbags reads every connection when given none
            return out
        for connection, timestamp, rawdata in reader.messages(connections=connections):
            msg = reader.deserialize(rawdata, connection.msgtype)
            out.setdefault(connection.topic, []).append((timestamp, msg))
    return out


def to_plain(value: Any) -> Any:
    """A message of any of the readers (rclpy, rosbags, mcap_ros2) as nested dicts and lists of
    Python scalars, so messages from different libraries compare with ``==``."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (bytes, bytearray, memoryview)):
        return list(bytes(value))
    if hasattr(value, "tolist") and hasattr(value, "dtype"):  # numpy array / scalar
        return to_plain(value.tolist())
    if isinstance(value, (list, tuple, array.array)):
        return [to_plain(v) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):  # rosbags
        return {f.name: to_plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if not f.name.startswith("__") and not f.name.isupper()}
        # (rosbags adds __msgtype__ and the constants; ROS field names are lower case)
    fields_of = getattr(value, "get_fields_and_field_types", None)  # rclpy
    if callable(fields_of):
        return {name: to_plain(_rclpy_octets(getattr(value, name), ftype))
                for name, ftype in fields_of().items()}
    slots = getattr(type(value), "__slots__", None)  # mcap_ros2 dynamic classes
    if slots:
        return {name: to_plain(getattr(value, name)) for name in slots}
    raise TypeError(f"to_plain: cannot convert {type(value).__name__}")


def _rclpy_octets(value: Any, ftype: str) -> Any:
    """rclpy keeps ``byte`` as a 1-byte ``bytes`` and ``byte[]`` as a list of them; the other
    readers give integers: convert."""
    if ftype == "octet" and isinstance(value, bytes) and len(value) == 1:
        return value[0]
    if ftype.startswith(("sequence<octet", "octet[")):
        return [v[0] if isinstance(v, bytes) and len(v) == 1 else v for v in value]
    return value


def plain_by_topic(messages: Mapping[str, Sequence[tuple[int, Any]]]) -> dict[str, list]:
    """{topic: [(log_time, plain message)]} from the output of a reader."""
    return {topic: [(t, to_plain(m)) for t, m in items] for topic, items in messages.items()}


# -- recovery of a truncated file ------------------------------------------------------------------
@dataclass
class McapScan:
    """What a sequential scan of an MCAP file found before the end or the first damaged record."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    data_end: bool = False  # the DataEnd record was reached (all messages present)
    complete: bool = False  # the footer and closing magic were read: nothing is missing
    error: str = ""  # why the scan stopped early ("" if it reached the end)


def scan_mcap(path: Path | str) -> McapScan:
    """Read an MCAP file front to back, record by record, stopping at the first record that is
    truncated or damaged (chunk CRCs are checked). Each chunk is taken whole or not at all, so
    the messages returned are exactly those of the complete chunks: no corrupt message."""
    scan = McapScan()
    footer = False
    with open(path, "rb") as f:
        reader = StreamReader(f, emit_chunks=True, validate_crcs=False)
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    inner = breakup_chunk(record, validate_crc=True)
                    for r in inner:
                        _add_record(scan, r)
                elif isinstance(record, DataEnd):
                    scan.data_end = True
                elif isinstance(record, Footer):
                    footer = True
                else:
                    _add_record(scan, record)
        except Exception as exc:  # noqa: BLE001 - truncation shows up as EndOfFile, struct.error,
            # CRC or decompression errors (each library its own type): all mean "stop here"
            scan.error = f"{type(exc).__name__}: {exc}"
    scan.complete = footer and not scan.error
    return scan


def _add_record(scan: McapScan, record) -> None:
    if isinstance(record, Schema):
        scan.schemas[record.id] = record
    elif isinstance(record, Channel):
        scan.channels[record.id] = record
    elif isinstance(record, Message):
        if record.channel_id in scan.channels:
            scan.messages.append(record)
    elif isinstance(record, Metadata):
        scan.metadata.append(record)


@dataclass(frozen=True)
class ReindexReport:
    """What :func:`reindex` did."""

    bag: Path
    messages: int
    topics: dict[str, int]
    was_complete: bool
    rewritten: bool
    error: str


def reindex(bag_dir: Path | str, *, rewrite: bool = True, chunk_size: int = 256 * 1024,
            compression: str = "none") -> ReindexReport:
    """Regenerate ``metadata.yaml`` of a single-file MCAP bag from the ``.mcap`` itself.

    If the file is incomplete (the writer was killed) and ``rewrite`` is true, the readable
    prefix (:func:`scan_mcap`) is first rewritten as a complete MCAP (same schemas, channels,
    messages, times; summary and indexes added); the damaged original is kept next to it as
    ``<file>.truncated``. Like ``ros2 bag reindex``, but it also repairs the file, so readers that
    need an MCAP summary (``rosbags``) read it too.
    """
    bag = Path(bag_dir)
    candidates = sorted(bag.glob("*.mcap"))
    if len(candidates) != 1:
        raise BagError(f"{bag}: expected exactly one .mcap file, found {len(candidates)}")
    path = candidates[0]
    scan = scan_mcap(path)
    topics: dict[str, TopicRecord] = {}
    counts: dict[int, int] = {}
    start, end = None, 0
    for m in scan.messages:
        counts[m.channel_id] = counts.get(m.channel_id, 0) + 1
        start = m.log_time if start is None else min(start, m.log_time)
        end = max(end, m.log_time)
    for cid, ch in scan.channels.items():
        schema = scan.schemas.get(ch.schema_id)
        type_name = schema.name if schema else ""
        type_hash = ch.metadata.get("topic_type_hash", "")
        if not type_hash and type_name:
            try:
                type_hash = message_definition(type_name).type_hash
            except (BagError, ValueError):
                type_hash = ""
        topics[ch.topic] = TopicRecord(ch.topic, type_name,
                                       tuple(qos_from_yaml(ch.metadata.get("offered_qos_profiles",
                                                                           ""))),
                                       type_hash, counts.get(cid, 0))
    custom = {}
    for md in scan.metadata:
        if md.name == "rosbag2":
            try:
                custom = yaml.safe_load(md.metadata.get("serialized_metadata", "")).get(
                    "custom_data") or {}
            except (yaml.YAMLError, AttributeError):
                pass
    info = build_metadata(path.name, topics.values(), start or 0, end, custom_data=custom)
    rewritten = False
    if rewrite and not scan.complete:
        tmp = path.with_suffix(".mcap.tmp")
        if tmp.exists():
            tmp.unlink()
        _rewrite(scan, tmp, chunk_size, compression, info)
        os.replace(path, path.parent / (path.name + ".truncated"))
        os.replace(tmp, path)
        rewritten = True
    write_metadata_yaml(bag, info)
    return ReindexReport(bag, info["message_count"], {t.name: t.message_count
                                                      for t in topics.values()},
                         scan.complete, rewritten, scan.error)


def _rewrite(scan: McapScan, target: Path, chunk_size: int, compression: str,
             info: Mapping) -> None:
    """A complete MCAP with the scanned records; the "rosbag2" metadata record is replaced by
    one holding ``info``."""
    f = _DirectFile(target)
    try:
        w = Writer(f, chunk_size=chunk_size, compression=COMPRESSIONS[compression])
        w.start(profile=PROFILE, library=_LIBRARY)
        schema_ids = {sid: w.register_schema(s.name, s.encoding, s.data)
                      for sid, s in sorted(scan.schemas.items())}
        channel_ids = {cid: w.register_channel(c.topic, c.message_encoding,
                                               schema_ids.get(c.schema_id, 0), dict(c.metadata))
                       for cid, c in sorted(scan.channels.items())}
        for m in scan.messages:
            w.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time,
                          m.sequence)
        for md in scan.metadata:
            if md.name != "rosbag2":
                w.add_metadata(md.name, dict(md.metadata))
        w.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(dict(info),
                                                                         sort_keys=False)})
        w.finish()
        f.fsync()
    finally:
        f.close()


# -- command line ----------------------------------------------------------------------------------
def summary(bag_dir: Path | str) -> str:
    """A short text like ``ros2 bag info``: files, duration, counts per topic and type."""
    info = read_metadata_yaml(Path(bag_dir))
    lines = [f"bag: {bag_dir}",
             f"version: {info['version']}  storage: {info['storage_identifier']}",
             f"files: {', '.join(info['relative_file_paths'])}",
             f"duration: {info['duration']['nanoseconds'] * 1e-9:.3f} s  "
             f"start: {info['starting_time']['nanoseconds_since_epoch'] * 1e-9:.3f} s",
             f"messages: {info['message_count']}"]
    for t in info["topics_with_message_count"]:
        md = t["topic_metadata"]
        lines.append(f"  {md['name']:<44} {md['type']:<46} {t['message_count']}")
    return "\n".join(lines)


def benchmark(folder: Path | str, n: int = 20000, chunk_size: int = 256 * 1024) -> dict:
    """Throughput of this module on ``n`` 7-joint JointState messages (CDR from the rosbags
    serializer): write, raw read, decoded read by each reader, scan + reindex of a truncated
    copy. Returns {step: messages per second}."""
    import time
    import numpy as np
    store = _typestore()
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    names = [f"joint_{i}" for i in range(1, 8)]
    payloads = [bytes(store.serialize_cdr(JointState(
        Header(Time(k // 1000, (k % 1000) * 1_000_000), "world"), names,
        np.full(7, 0.001 * k), np.full(7, -0.001 * k), np.full(7, 0.5)),
        "sensor_msgs/msg/JointState")) for k in range(n)]
    folder = Path(folder)
    rates = {}
    t0 = time.perf_counter()
    with BagWriter(folder / "bench", chunk_size=chunk_size) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        for k, data in enumerate(payloads):
            w.write("/joint_states", k * 1_000_000, data)
    rates["write"] = n / (time.perf_counter() - t0)
    for name, fn in (("iter_raw", lambda b: sum(1 for _ in iter_raw(b))),
                     ("read_mcap (decoded)", read_mcap), ("read_rosbags (decoded)", read_rosbags)):
        t0 = time.perf_counter()
        fn(folder / "bench")
        rates[name] = n / (time.perf_counter() - t0)
    cut = folder / "cut"
    cut.mkdir()
    data = (folder / "bench" / "bench_0.mcap").read_bytes()
    (cut / "cut_0.mcap").write_bytes(data[: int(len(data) * 0.9)])
    t0 = time.perf_counter()
    report = reindex(cut)
    rates["scan + reindex (truncated, rewrite)"] = report.messages / (time.perf_counter() - t0)
    rates["size [bytes/message]"] = len(data) / n
    return rates


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m smooth_constraint_control.recording.bag_io",
                                     description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p_re = sub.add_parser("reindex", help="regenerate metadata.yaml (and repair a truncated .mcap)")
    p_re.add_argument("bag")
    p_re.add_argument("--no-rewrite", action="store_true",
                      help="only write metadata.yaml, leave the .mcap as it is")
    p_info = sub.add_parser("info", help="print the metadata like `ros2 bag info`")
    p_info.add_argument("bag")
    p_bench = sub.add_parser("bench", help="measure write/read/recovery throughput")
    p_bench.add_argument("--messages", type=int, default=20000)
    args = parser.parse_args(argv)
    try:
        if args.command == "reindex":
            r = reindex(args.bag, rewrite=not args.no_rewrite)
            state = "complete" if r.was_complete else f"truncated ({r.error})"
            print(f"{r.bag}: file was {state}; {r.messages} messages recovered"
                  f"{'; .mcap rewritten' if r.rewritten else ''}; metadata.yaml written")
        elif args.command == "bench":
            import tempfile
            with tempfile.TemporaryDirectory() as tmp:
                for step, value in benchmark(tmp, args.messages).items():
                    print(f"{step:<40} {value:12.0f}")
        else:
            print(summary(args.bag))
    except BagError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
