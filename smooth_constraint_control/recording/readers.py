"""Reading a bag without ROS, with two independent readers, and comparing their messages.

:func:`read_mcap` (``mcap`` + ``mcap_ros2`` decoders, using the definitions embedded in the file)
and :func:`read_rosbags` (``rosbags`` AnyReader, also from the embedded definitions) both give
``{topic: [(log_time_ns, message), ...]}`` in log-time order; :func:`iter_raw` gives the
serialized messages; :func:`to_plain` turns messages of either reader (and rclpy messages) into
nested dicts/lists so they can be compared.
"""

from __future__ import annotations

import array
import dataclasses
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, Sequence

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from .definitions import typestore
from .metadata import BagError, mcap_files
from .recovery import recovery_hint, scan_mcap

@dataclass(frozen=True)
class RawMessage:
    """One serialized message of a bag."""

    topic: str
    type_name: str
    log_time: int
    publish_time: int
    data: bytes


@contextmanager
def _reading(bag_dir: Path | str):
    """A reader's own errors (mcap's, rosbags', struct's, a decoding error on a flipped byte) as
    one BagError naming the bag and the recovery command."""
    try:
        yield
    except BagError:
        raise
    except Exception as exc:  # noqa: BLE001 - each library raises its own types for damage
        raise BagError(f"{bag_dir}: cannot be read ({type(exc).__name__}: {exc}); "
                       f"{recovery_hint(bag_dir)}") from exc


def iter_raw(bag_dir: Path | str, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
    """Serialized messages of the bag in log-time order (ties: file order), optionally filtered."""
    wanted = None if topics is None else list(topics)
    for path in mcap_files(bag_dir):
        with _reading(bag_dir), open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            for schema, channel, message in reader.iter_messages(topics=wanted,
                                                                 log_time_order=True):
                yield RawMessage(channel.topic, schema.name if schema else "", message.log_time,
                                 message.publish_time, bytes(message.data))


def bag_topics(bag_dir: Path | str) -> dict[str, str]:
    """{topic: type} of the bag, from its MCAP summary (or a scan of a truncated file)."""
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
    out: dict[str, list[tuple[int, Any]]] = {}
    wanted = None if topics is None else list(topics)
    for path in mcap_files(bag_dir):
        with _reading(bag_dir), open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
            for _, channel, message, decoded in reader.iter_decoded_messages(
                    topics=wanted, log_time_order=True):
                out.setdefault(channel.topic, []).append((message.log_time, decoded))
    return out


def read_rosbags(bag_dir: Path | str, topics: Iterable[str] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """{topic: [(log_time_ns, message)]} decoded by ``rosbags`` (AnyReader: metadata.yaml, then
    the definitions embedded in the bag; the Jazzy type store only for types it lacks; only
    ``topics`` if given)."""
    out: dict[str, list[tuple[int, Any]]] = {}
    wanted = None if topics is None else set(topics)
    with _reading(bag_dir), AnyReader([Path(bag_dir)], default_typestore=typestore()) as reader:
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
