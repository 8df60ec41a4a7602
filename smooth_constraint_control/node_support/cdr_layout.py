"""Where the numbers of one message shape sit in its serialized (CDR) bytes, found once, so that a
message of that shape is written and read with NumPy instead of building or parsing its Python
objects (a 151-point MultiDOFJointTrajectory: 3.4 ms to build and 1.5 ms to serialize, 3.9 ms to
deserialize and 0.6 ms to convert, against ~20 µs each way here; benchmarks/system_rate.py).

A :class:`Layout` is made from a template message of the shape, built by the contract's own
``*_to_msg`` from marker values (every float64 and every second count unique) and serialized by
rclpy: the marker positions are the slots, every other byte is structure (lengths, padding,
names, frame, the fields the shape holds constant). So the layout is rclpy's serializer's, not a
second writer of CDR:

- :meth:`Layout.encode`: the template's bytes with the slots filled; equal byte for byte to
  what a publisher of ``*_to_msg(value)`` puts on the wire, except CDR's alignment padding, which
  rclpy's serializer leaves as its buffer held it (it differs between two serializations of one
  message) and the layout writes as zeros (:func:`padding`; test/test_bound_codecs.py);
- :meth:`Layout.decode`: the slot values of bytes whose every structural byte (padding aside)
  equals the template's (same length, names, point count, fields), else None: the caller then takes the
  general path (``deserialize_message`` and ``*_from_msg``, which say what is wrong).

Times travel as int32 seconds and uint32 nanoseconds (builtin_interfaces Time / Duration):
encoded from integer nanoseconds, decoded to ``sec + nanosec * 1e-9`` (what ``time_from_msg``
computes, bit for bit).
"""

from __future__ import annotations

import struct
from typing import Callable, Mapping, Sequence

import numpy as np
from rclpy.serialization import serialize_message
from rosidl_parser import definition as d

NS = 1_000_000_000
_ENCAPSULATION = 4                 # CDR header; float64 and int32 are aligned after it
_SEC_BASE = 4_000_001              # second markers: odd, above any length, exact in ns as float64
_FLOAT_BASE, _FLOAT_STEP = 3.0, 2.0 ** -30


class LayoutError(ValueError):
    """The template's markers were not found once each, or its padding not where CDR puts it:
    no layout for this shape (the general path is taken)."""


_PRIMITIVE_SIZE = {"double": 8, "float": 4, "int64": 8, "uint64": 8, "int32": 4, "uint32": 4,
                   "int16": 2, "uint16": 2, "int8": 1, "uint8": 1, "char": 1, "byte": 1,
                   "octet": 1, "boolean": 1}


def padding(msg, size: int) -> tuple[np.ndarray, int]:
    """The byte offsets (in the serialized message, header included) of CDR's alignment padding
    in ``msg`` serialized to ``size`` bytes: their content is whatever the serializer's buffer held
    (it differs from one serialization to the next), so a layout ignores them. Found by walking the
    message's fields with CDR's alignment rules (a primitive of n bytes at a multiple of n from
    the header's end, strings and sequence lengths as uint32), and the size of the content: what
    a publisher puts on the wire. ``serialize_message`` can return more (its size estimate: 8
    bytes per JointTrajectoryPoint; a bag holds the 7300 bytes of a 151-point smoothed force
    trajectory, serialize_message 8508), bytes that a strict reader (rosbags) refuses. LayoutError
    if the walk ends beyond ``size`` (no layout: the general path)."""
    gaps: list[int] = []

    def align(off: int, n: int) -> int:
        new = -(-off // n) * n
        gaps.extend(range(off, new))
        return new

    def walk(value, kind, off: int) -> int:
        if isinstance(kind, d.BasicType):
            n = _PRIMITIVE_SIZE[kind.typename]
            return align(off, n) + n
        if isinstance(kind, d.AbstractString):
            return align(off, 4) + 4 + len(value.encode()) + 1
        if isinstance(kind, (d.AbstractSequence, d.Array)):
            if isinstance(kind, d.AbstractSequence):
                off = align(off, 4) + 4
            items = value
            if isinstance(kind.value_type, d.BasicType) and len(items):
                n = _PRIMITIVE_SIZE[kind.value_type.typename]
                return align(off, n) + n * len(items)
            for item in items:
                off = walk(item, kind.value_type, off)
            return off
        if isinstance(kind, d.NamespacedType):
            for slot, sub in zip(value.__slots__, type(value).SLOT_TYPES):
                off = walk(getattr(value, slot), sub, off)
            return off
        raise LayoutError(f"no CDR walk for {type(kind).__name__}")

    fields = [(getattr(msg, slot), sub) for slot, sub in zip(msg.__slots__, type(msg).SLOT_TYPES)]
    off = 0
    for value, kind in fields:
        off = walk(value, kind, off)
    if off > size - _ENCAPSULATION:
        raise LayoutError(f"CDR walk of {type(msg).__name__} ends at {off}, beyond {size - _ENCAPSULATION}")
    return np.asarray(gaps, dtype=np.int64) + _ENCAPSULATION, off + _ENCAPSULATION


class Markers:
    """Unique marker values for a template message: float64 slots and second counts."""

    def __init__(self):
        self._floats = 0
        self._secs = 0

    def floats(self, shape) -> np.ndarray:
        n = int(np.prod(shape))
        out = _FLOAT_BASE + (self._floats + np.arange(n)) * _FLOAT_STEP
        self._floats += n
        return out.reshape(shape)

    def seconds(self, n: int) -> np.ndarray:
        """n times [s] (as a message's stamps or durations carry them) with unique seconds."""
        out = (_SEC_BASE + 2 * (self._secs + np.arange(n))).astype(float) + 0.5
        self._secs += n
        return out


def _words(data: bytes, dtype: str) -> np.ndarray:
    size = np.dtype(dtype).itemsize
    return np.frombuffer(data, dtype=dtype, offset=_ENCAPSULATION,
                         count=(len(data) - _ENCAPSULATION) // size)


def _find(words: np.ndarray, markers: np.ndarray, what: str) -> np.ndarray:
    """The word index of every marker (found exactly once), shaped like ``markers``."""
    flat = markers.ravel()
    order = np.argsort(flat)
    hits = np.nonzero(np.isin(words, flat))[0]
    found = words[hits]
    if len(hits) != flat.size or len(np.unique(found)) != flat.size:
        raise LayoutError(f"{what}: {len(hits)} marker words for {flat.size} slots")
    idx = np.empty(flat.size, dtype=np.int64)
    idx[order] = hits[np.argsort(found)]
    return idx.reshape(markers.shape)


def layout_of(msg, floats: Mapping[str, np.ndarray], times: Mapping[str, np.ndarray]) -> Layout:
    """The layout of ``msg``, a message built with the marker values ``floats`` and ``times``
    (:class:`Markers`), from rclpy's own serialization of it."""
    data = serialize_message(msg)
    pad, size = padding(msg, len(data))
    return Layout(data[:size], floats, times, pad)


class Layout:
    """The slots of one message shape: float64 fields and time fields (see the module doc)."""

    def __init__(self, data: bytes, floats: Mapping[str, np.ndarray],
                 times: Mapping[str, np.ndarray], pad: np.ndarray = ()):
        buf = bytearray(data)
        for i in pad:         # padding zeroed: encode writes zeros, matches ignores it
            buf[i] = 0
        self.template = bytes(buf)
        f64, u32 = _words(self.template, "<f8"), _words(self.template, "<u4")
        self.floats = {k: _find(f64, np.asarray(v, float), k) for k, v in floats.items()}
        secs = {k: np.floor(np.asarray(v, float)).astype(np.uint32) for k, v in times.items()}
        self.times = {k: _find(u32, v, k) for k, v in secs.items()}
        structural = np.ones(len(self.template), dtype=bool)
        structural[np.asarray(pad, dtype=np.int64)] = False
        for idx in self.floats.values():
            b = _ENCAPSULATION + 8 * idx.ravel()
            structural[(b[:, None] + np.arange(8)).ravel()] = False
        for idx in self.times.values():
            b = _ENCAPSULATION + 4 * idx.ravel()
            structural[(b[:, None] + np.arange(8)).ravel()] = False   # sec, then nanosec
        self._where = np.nonzero(structural)[0]
        self._structure = np.frombuffer(self.template, np.uint8)[self._where].copy()

    @property
    def size(self) -> int:
        return len(self.template)

    def float_span(self, name: str) -> tuple[int, int]:
        """(byte offset, count) of float field ``name``; LayoutError unless it is one contiguous
        run of words in a 1-D field."""
        idx = self.floats[name]
        sl = _as_slice(idx)
        if not isinstance(sl, slice) or idx.ndim != 1:
            raise LayoutError(f"{name}: not one contiguous run of words")
        return _ENCAPSULATION + 8 * sl.start, sl.stop - sl.start

    def structure_runs(self, exclude: slice | None = None) -> list[tuple[int, int, bytes]]:
        """The structural bytes (outside the slots and the padding; also outside ``exclude``) as
        runs (start, stop, template bytes): what bytes of this shape hold, compared run by run."""
        structural = np.zeros(self.size, dtype=bool)
        structural[self._where] = True
        if exclude is not None:
            structural[exclude] = False
        edges = np.flatnonzero(np.diff(np.r_[0, structural.astype(np.int8), 0]))
        return [(int(a), int(b), self.template[a:b]) for a, b in zip(edges[::2], edges[1::2])]

    def encode(self, floats: Mapping[str, np.ndarray], ns: Mapping[str, np.ndarray]) -> bytes:
        """The bytes of the message with these float64 values and times (integer ns >= 0)."""
        buf = bytearray(self.template)
        f64, u32 = _words(buf, "<f8"), _words(buf, "<u4")
        for name, idx in self.floats.items():
            f64[idx] = floats[name]
        for name, idx in self.times.items():
            t = np.asarray(ns[name], dtype=np.int64)
            u32[idx] = t // NS
            u32[idx + 1] = t % NS
        return bytes(buf)

    def matches(self, data: bytes) -> bool:
        return len(data) == len(self.template) and np.array_equal(
            np.frombuffer(data, np.uint8)[self._where], self._structure)

    def decode(self, data: bytes) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]] | None:
        """({field: float64 values}, {field: times [s] as sec + nanosec·1e-9}), or None when the
        bytes are not of this shape."""
        if not self.matches(data):
            return None
        f64, u32 = _words(data, "<f8"), _words(data, "<u4")
        floats = {k: f64[idx].copy() for k, idx in self.floats.items()}
        times = {}
        for k, idx in self.times.items():
            sec = u32[idx].view(np.int32).astype(float)
            times[k] = sec + u32[idx + 1].astype(float) * 1e-9
        return floats, times


def times_ns(t) -> np.ndarray:
    """Seconds to the integer nanoseconds a Time / Duration message carries (``time_to_msg``:
    ``int(round(t * 1e9))``, half to even); raises ValueError outside [0, 2^31) s."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if not np.all(np.isfinite(t)) or np.any(t < 0) or np.any(t >= 2.0 ** 31):
        raise ValueError("times outside [0, 2^31) s")
    return np.rint(t * 1e9).astype(np.int64)


def _as_slice(idx: np.ndarray):
    """A slice for word indices that are one ascending contiguous run, else the indices."""
    flat = idx.ravel()
    if len(flat) and np.array_equal(flat, np.arange(flat[0], flat[0] + len(flat))):
        return slice(int(flat[0]), int(flat[0]) + len(flat))
    return flat


class SlotWriter:
    """One buffer holding a layout's template, its slots written in place and copied out per
    message: for the few-slot messages of every simulation step, where building a message (or a
    fresh buffer and its NumPy views, :meth:`Layout.encode`) costs more than the message itself.
    Each :meth:`floats` / :meth:`time` name is a layout field; the bytes equal
    :meth:`Layout.encode` of the same values."""

    def __init__(self, layout: Layout):
        self._buf = bytearray(layout.template)
        self._f64, self._u32 = _words(self._buf, "<f8"), _words(self._buf, "<u4")
        self._floats = {k: _as_slice(idx) for k, idx in layout.floats.items()}
        self._times = {k: int(idx.ravel()[0]) for k, idx in layout.times.items() if idx.size == 1}

    def floats(self, name: str, values) -> None:
        self._f64[self._floats[name]] = values

    def time(self, name: str, ns: int) -> None:
        """A Time / Duration field from integer nanoseconds in [0, 2^32) s."""
        i = self._times[name]
        self._u32[i] = ns // NS
        self._u32[i + 1] = ns % NS

    def bytes(self) -> bytes:
        return bytes(self._buf)

    def stamped(self, time_name: str, float_names: Sequence[str]) -> Callable[..., bytes]:
        """``write(ns, *values) -> bytes``: :meth:`time` of ``time_name`` and :meth:`floats` of
        each of ``float_names``, then :meth:`bytes`, in one call with the slots looked up once
        (the sim's per-step messages)."""
        i = self._times[time_name]
        slots = [self._floats[name] for name in float_names]
        f64, u32, buf = self._f64, self._u32, self._buf

        def write(ns: int, *values) -> bytes:
            u32[i] = ns // NS
            u32[i + 1] = ns % NS
            for slot, v in zip(slots, values):
                f64[slot] = v
            return bytes(buf)

        return write


class SlotReader:
    """The counterpart of :class:`SlotWriter`: a layout's time and float64 fields read from bytes
    of its shape with a few slices, for the few-slot messages of every simulation step (each float
    field one contiguous run of words, the structure compared run by run of bytes): the same values
    and the same refusals as :meth:`Layout.decode`, without its gathers. LayoutError for a layout
    whose float fields are not contiguous runs."""

    def __init__(self, layout: Layout):
        self._size = layout.size
        self._runs = layout.structure_runs()
        self._floats = {name: layout.float_span(name) for name in layout.floats}
        self._times = {k: _ENCAPSULATION + 4 * int(idx.ravel()[0])
                       for k, idx in layout.times.items() if idx.size == 1}

    def stamped(self, time_name: str, float_names: Sequence[str]) -> Callable[[bytes], tuple | None]:
        """``read(data) -> (time [s], *float fields) | None``: the time as ``Layout.decode`` gives
        it (sec + nanosec·1e-9), the fields as fresh arrays; None for bytes of another shape."""
        at = self._times[time_name]
        spans = [self._floats[name] for name in float_names]
        runs, size = self._runs, self._size
        unpack, frombuffer = struct.Struct("<iI").unpack_from, np.frombuffer

        def read(data: bytes):
            if len(data) != size:
                return None
            for a, b, want in runs:
                if data[a:b] != want:
                    return None
            sec, nanosec = unpack(data, at)
            return (float(sec) + float(nanosec) * 1e-9,
                    *(frombuffer(data, "<f8", n, off).copy() for off, n in spans))

        return read
