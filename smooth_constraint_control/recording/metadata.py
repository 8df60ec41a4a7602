"""The rosbag2 side of a bag folder: format constants, QoS profiles and ``metadata.yaml``.

What rosbag2 Jazzy's recorder with ``--storage mcap`` writes (``rosbag2_storage/yaml.hpp``,
metadata version 9): ``<bag>/metadata.yaml`` (``rosbag2_bagfile_information``) next to
``<bag>/<bag>_0.mcap``; each MCAP channel carries its offered QoS profiles as a YAML string in
the same format. Imports no ROS.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import yaml

METADATA_VERSION = 9  # what rosbag2 Jazzy (0.26) writes; QoS as a list with policy names
STORAGE_ID = "mcap"
SERIALIZATION_FORMAT = "cdr"
SCHEMA_ENCODING = "ros2msg"
PROFILE = "ros2"


class BagError(RuntimeError):
    """A bag that cannot be written or read; the text names the file and the reason."""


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


#: the rosbag2 metadata file of a bag folder
METADATA_FILE = "metadata.yaml"


def write_metadata_yaml(bag_dir: Path, info: Mapping) -> Path:
    """Write ``metadata.yaml`` atomically (temp file + rename)."""
    path = Path(bag_dir) / METADATA_FILE
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": dict(info)}, sort_keys=False))
    tmp.replace(path)
    return path


def read_metadata_yaml(bag_dir: Path) -> dict:
    path = Path(bag_dir) / METADATA_FILE
    try:
        return yaml.safe_load(path.read_text())["rosbag2_bagfile_information"]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise BagError(f"{path}: not a rosbag2 metadata file ({exc})") from exc


def mcap_files(bag_dir: Path | str) -> list[Path]:
    """The bag's storage files: from ``metadata.yaml`` if present, else every ``*.mcap``."""
    bag = Path(bag_dir)
    if bag.is_file():
        return [bag]
    if (bag / METADATA_FILE).exists():
        info = read_metadata_yaml(bag)
        return [bag / p for p in info["relative_file_paths"]]
    files = sorted(bag.glob("*.mcap"))
    if not files:
        raise BagError(f"{bag}: no metadata.yaml and no .mcap file")
    return files
