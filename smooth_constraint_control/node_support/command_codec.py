"""``/effort_controller/commands`` as serialized bytes: the controller writes its labelled command
in place (:meth:`CommandCodec.encode`), the sim reads it from its raw subscription
(:meth:`CommandCodec.decode`), without the Float64MultiArray and MultiArrayDimension objects.

The command is a Float64MultiArray whose single dimension is labelled ``joints@<sec>.<nanosec>``
(contract.command_msgs): its label's length changes with the number of digits of the seconds, so
the codec keeps one :class:`~.cdr_layout.Layout` per digit count (1 to 9: up to 31 years of sim
time), each found from rclpy's own serialization of a template command, with the label's digits
written and read at their place. Bytes of any other shape (no label or another one, another
length, more dimensions, a data offset, garbage) decode to None and the reader takes them the
general way (``deserialize_message`` and ``command_from_msg``); a stamp or a τ the codec does not
cover is encoded the general way too. Equal to rclpy's serialization but CDR's padding (zeros
here), and read bit for bit as ``command_from_msg`` (test/test_command_codec.py).
"""

from __future__ import annotations

import re
import struct

import numpy as np
from rclpy.serialization import serialize_message

from smooth_constraint_control.contract.bound_msgs import time_parts
from smooth_constraint_control.contract.command_msgs import LABEL_PREFIX, command_to_msg

from .cdr_layout import LayoutError, Markers, layout_of

_PREFIX = f"{LABEL_PREFIX}@".encode()
MAX_DIGITS = 9                       # seconds < 1e9: a builtin_interfaces Time (int32) holds them


class _Shape:
    """The layout of the commands of n joints whose label's seconds have ``digits`` digits."""

    def __init__(self, n: int, digits: int):
        markers = Markers().floats(n)
        msg = command_to_msg(markers, float("1" * digits) + 0.5)     # "joints@11..1.500000000"
        layout = layout_of(msg, {"data": markers}, {})
        self.template, self.size = layout.template, layout.size
        at = self.template.index(_PREFIX) + len(_PREFIX)
        self.digits = slice(at, at + digits + 10)                   # "<sec>.<nanosec>"
        self.data = layout.float_span("data")
        self.runs = layout.structure_runs(exclude=self.digits)
        self.buffer = bytearray(self.template)
        self.floats = np.frombuffer(self.buffer, "<f8", n, self.data[0])
        self.pattern = re.compile(rb"\d{%d}\.\d{9}" % digits)


class CommandCodec:
    """Labelled effort commands of ``n`` joints <-> bytes (see the module doc)."""

    def __init__(self, n: int):
        self.n = int(n)
        self._shapes: dict[int, _Shape] = {}
        for digits in range(1, MAX_DIGITS + 1):     # all at start-up, none in a callback
            try:
                self._shapes[digits] = _Shape(self.n, digits)
            except LayoutError:                     # (that length: the general path)
                pass
        self._label_length = struct.Struct("<I").unpack_from

    def encode(self, tau: np.ndarray, stamp: float | None) -> bytes:
        """The bytes of ``command_to_msg(tau, stamp)``."""
        tau = np.asarray(tau, dtype=float)
        if stamp is not None and tau.shape == (self.n,):
            sec, nanosec = time_parts(stamp)
            text = f"{sec}.{nanosec:09d}".encode()
            shape = self._shapes.get(len(text) - 10) if sec >= 0 else None
            if shape is not None:
                shape.buffer[shape.digits] = text
                shape.floats[:] = tau
                return bytes(shape.buffer)
        return serialize_message(command_to_msg(tau, stamp))

    def decode(self, data: bytes) -> tuple[np.ndarray, float] | None:
        """(τ, stamp) as ``command_from_msg`` reads them (τ possibly non-finite: the reader checks
        it), or None for bytes of another shape."""
        if len(data) < 12:
            return None
        # the label's length (with its NUL): after the header and the dimension count
        shape = self._shapes.get(self._label_length(data, 8)[0] - 1 - len(_PREFIX) - 10)
        if shape is None or len(data) != shape.size:
            return None
        for a, b, want in shape.runs:
            if data[a:b] != want:
                return None
        digits = data[shape.digits]
        if shape.pattern.fullmatch(digits) is None:
            return None
        sec, nanosec = digits.split(b".")
        off, n = shape.data
        return (np.frombuffer(data, "<f8", n, off).copy(),
                int(sec) + int(nanosec) * 1e-9)                    # bound_msgs.time_from_msg
