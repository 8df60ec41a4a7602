"""Message definitions and type hashes as rosbag2 embeds them in an MCAP bag (no ROS import).

A schema is the type's ``.msg`` text with every dependency appended after a line of 80 "=" and
``MSG: pkg/Type`` (rosbag2's LocalMessageDefinitionSource); the hash is the type's RIHS01 hash.
Source: the installed interface files (``share/<pkg>/msg``), else the ``rosbags`` Jazzy type store.
"""

from __future__ import annotations

import json
import os
import re
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_typestore

from smooth_constraint_control.contract.topics import split_type

from .metadata import SCHEMA_ENCODING, BagError

DEFINITION_SEPARATOR = "=" * 80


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
def typestore():
    """The rosbags type store of ROS 2 Jazzy (built once)."""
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
        store = typestore()
        try:
            if text is None:
                text, _ = store.generate_msgdef(full, ros_version=2)
            if type_hash is None:
                type_hash = store.hash_rihs01(full)
        except Exception as exc:  # rosbags raises its own TypesysError subclasses
            raise BagError(f"no message definition found for {full}: {exc}") from exc
    return MessageDefinition(full, SCHEMA_ENCODING, text, type_hash)
