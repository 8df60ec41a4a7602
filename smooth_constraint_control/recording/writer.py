"""Writing a rosbag2 bag with MCAP storage from serialized (CDR) messages, without ROS.

Layout written (``rosbag2_storage_mcap/src/mcap_storage.cpp``)::

    <bag>/metadata.yaml      rosbag2_bagfile_information, version 9 (:mod:`.metadata`)
    <bag>/<bag>_0.mcap       profile "ros2"; one Schema per type (:mod:`.definitions`); one Channel
                             per topic (message encoding "cdr", metadata "offered_qos_profiles" =
                             YAML string, "topic_type_hash" = RIHS01); Message log_time = receive
                             time, publish_time = send time; a Metadata record "rosbag2"
                             {"serialized_metadata": <the metadata as YAML>} written at open and
                             again at close; chunk index, message index, statistics and summary
                             offsets at close.

Robustness: the file is written without a user-space buffer, so every completed chunk is in
the kernel (and survives SIGKILL of the writer) as soon as it is written; :meth:`BagWriter.flush`
closes the open chunk early (the recorder calls it periodically). A file that lost its end has a
readable prefix of complete chunks (:mod:`.recovery`).
"""

from __future__ import annotations

import datetime as _dt
import os
from importlib.metadata import PackageNotFoundError, version as _pkg_version
from pathlib import Path
from typing import Mapping, Sequence

import yaml
from mcap.writer import CompressionType, Writer

from .definitions import message_definition
from .metadata import (METADATA_FILE, PROFILE, SERIALIZATION_FORMAT, BagError, QosProfile, TopicRecord,
                       build_metadata, qos_to_yaml, write_metadata_yaml)

COMPRESSIONS = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD,
                "lz4": CompressionType.LZ4}
MIN_CHUNK_SIZE = 1024

try:
    LIBRARY = f"smooth_constraint_control.recording (mcap-python {_pkg_version('mcap')})"
except PackageNotFoundError:  # pragma: no cover
    LIBRARY = "smooth_constraint_control.recording"


class DirectFile:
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
        self._made_folder = not self.path.exists()
        self.path.mkdir(parents=True, exist_ok=True)
        self.relative_file = f"{self.path.name}_0.mcap"
        self.mcap_path = self.path / self.relative_file
        self._custom = dict(custom_data or {})
        self._file = DirectFile(self.mcap_path)
        self._writer = Writer(self._file, chunk_size=int(chunk_size),
                              compression=COMPRESSIONS[compression])
        self._writer.start(profile=PROFILE, library=LIBRARY)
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

    def remove_if_empty(self) -> bool:
        """Close; a bag without a message goes (its files, and its folder if this writer made
        it): a run stopped before it began leaves no empty bag. True if it went."""
        if self.close()["message_count"]:
            return False
        for f in (self.mcap_path, self.path / METADATA_FILE):
            f.unlink(missing_ok=True)
        if self._made_folder and not any(self.path.iterdir()):
            self.path.rmdir()
        return True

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
