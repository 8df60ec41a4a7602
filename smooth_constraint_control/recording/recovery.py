"""Recovery of a bag whose MCAP file lost its end (the writer was killed): scan and reindex.

:func:`scan_mcap` reads the readable prefix of complete chunks; :func:`reindex` rewrites a
complete MCAP from it and regenerates ``metadata.yaml`` (like ``ros2 bag reindex``, but it also
repairs the file). CLI: ``python -m smooth_constraint_control.recording.info reindex <bag>``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import yaml
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import Writer

from .definitions import message_definition
from .metadata import (PROFILE, BagError, TopicRecord, build_metadata, mcap_files, qos_from_yaml,
                       write_metadata_yaml)
from .writer import COMPRESSIONS, LIBRARY, DirectFile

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
    offset: int = 0  # [bytes] where the last whole record ended (where a damage starts)
    damaged: list = field(default_factory=list)  # (byte offset, why) of each skipped chunk


def scan_mcap(path: Path | str) -> McapScan:
    """Read an MCAP file front to back, record by record, stopping at the first record that is
    truncated or damaged (the chunk CRCs and the data section's CRC are checked). Each chunk is
    taken whole or not at all, so the messages returned are exactly those of the complete chunks:
    no corrupt message."""
    scan = McapScan()
    footer = False
    with open(path, "rb") as f:
        reader = StreamReader(f, emit_chunks=True, validate_crcs=True)
        try:
            for record in reader.records:
                start, scan.offset = scan.offset, f.tell()
                if isinstance(record, Chunk):
                    try:
                        inner = breakup_chunk(record, validate_crc=True)
                    except Exception as exc:  # noqa: BLE001 - a damaged chunk (CRC, decompression):
                        # its framing held, so it is skipped whole and the scan goes on
                        scan.damaged.append((start, f"{type(exc).__name__}: {exc}"))
                        continue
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
    scan.complete = footer and not scan.error and not scan.damaged
    return scan


def recovery_hint(bag: Path | str, readable: int = 1) -> str:
    """What the user can do about a damaged bag that still holds ``readable`` messages."""
    if readable == 0:
        return "no message is readable: nothing to recover, record the run again"
    return f"recover what is readable with: python -m smooth_constraint_control.recording.info reindex {bag}"


def check_bag(bag_dir: Path | str) -> list[McapScan]:
    """The scans of the bag's files; BagError naming the file, the byte offset and the recovery
    command if one is empty, truncated or damaged (a flipped byte fails a CRC)."""
    bag = Path(bag_dir)
    scans = []
    for path in mcap_files(bag):
        if not path.is_file() or path.stat().st_size == 0:
            raise BagError(f"{path}: missing or empty MCAP file; {recovery_hint(bag, 0)}")
        scan = scan_mcap(path)
        if scan.damaged:
            at, why = scan.damaged[0]
            raise BagError(f"{path}: {len(scan.damaged)} damaged chunk(s), the first at byte {at} "
                           f"({why}); {len(scan.messages)} messages readable in the others; "
                           f"{recovery_hint(bag, len(scan.messages))}")
        if not scan.complete:
            raise BagError(f"{path}: truncated or damaged at byte {scan.offset} "
                           f"({scan.error or 'no footer'}); {len(scan.messages)} messages readable "
                           f"before it; {recovery_hint(bag, len(scan.messages))}")
        scans.append(scan)
    return scans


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
    if not scan.complete and not scan.messages:
        why = scan.error or "no footer"
        raise BagError(f"{path}: nothing could be recovered: no intact chunk ({why}; "
                       f"{len(scan.damaged)} damaged chunk(s)); the files are left as they are")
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
                         scan.complete, rewritten,
                         "; ".join(filter(None, [scan.error] + [f"chunk at byte {at} skipped ({why})"
                                                                for at, why in scan.damaged[:3]])))


def _rewrite(scan: McapScan, target: Path, chunk_size: int, compression: str,
             info: Mapping) -> None:
    """A complete MCAP with the scanned records; the "rosbag2" metadata record is replaced by
    one holding ``info``."""
    f = DirectFile(target)
    try:
        w = Writer(f, chunk_size=chunk_size, compression=COMPRESSIONS[compression])
        w.start(profile=PROFILE, library=LIBRARY)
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
