"""node_support.realtime.CpuLatency (the sim's ``cpu_dma_latency``): the request written as the
kernel's binary int32 and held only inside the block, read back from the kernel's own
/dev/cpu_dma_latency where this machine lets us (its value is the strictest request held); -1
asks nothing; a file that cannot be written gives one warning, never an exception."""

from __future__ import annotations

import os
import struct
from pathlib import Path

import pytest

from smooth_constraint_control.node_support.realtime import CPU_DMA_LATENCY, CpuLatency


class _Log:
    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(("info", text))

    def warning(self, text):
        self.lines.append(("warning", text))


def _kernel_latency() -> int:
    fd = os.open(CPU_DMA_LATENCY, os.O_RDONLY)
    try:
        return struct.unpack("=i", os.read(fd, 4))[0]
    finally:
        os.close(fd)


def _writable(path: str) -> bool:
    return os.path.exists(path) and os.access(path, os.R_OK | os.W_OK)


def test_the_request_is_written_as_an_int32_and_kept_open_inside_the_block(tmp_path):
    path = tmp_path / "latency"
    path.write_bytes(b"")
    log = _Log()
    with CpuLatency(25, log, path=str(path)) as request:
        assert request.applied
        assert struct.unpack("=i", path.read_bytes()) == (25,)
    assert not request.applied
    assert [kind for kind, _ in log.lines] == ["info"]


def test_minus_one_asks_nothing(tmp_path):
    path = tmp_path / "latency"
    path.write_bytes(b"untouched")
    with CpuLatency(-1, _Log(), path=str(path)) as request:
        assert not request.applied
    assert path.read_bytes() == b"untouched"


def test_a_file_that_cannot_be_written_gives_a_warning(tmp_path):
    log = _Log()
    with CpuLatency(0, log, path=str(tmp_path / "no" / "such" / "file")) as request:
        assert not request.applied
    assert len(log.lines) == 1 and log.lines[0][0] == "warning"
    assert "keep their idle states" in log.lines[0][1]


@pytest.mark.skipif(not _writable(CPU_DMA_LATENCY), reason=f"{CPU_DMA_LATENCY} not writable here")
def test_the_kernel_holds_the_request_inside_the_block_only():
    before = _kernel_latency()
    if before == 0:
        pytest.skip("another process holds a 0 us request already")
    with CpuLatency(0, _Log()) as request:
        assert request.applied and _kernel_latency() == 0
    assert _kernel_latency() == before
