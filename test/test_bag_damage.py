"""Damaged bags through the command-line tools a user runs (docs/system.md, "Reliability and security"):
200 flipped bytes, a 0-byte file, garbage, a file cut in half. ``info`` and ``bag_player`` exit 1
with one line naming the file, the byte offset and what to do; ``reindex`` recovers the intact
chunks (every recovered message equal to the original one at the same log time) or, when nothing
is intact, exits 1 and leaves the files as they are."""

from __future__ import annotations

import collections
import os
import random
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from smooth_constraint_control.recording import metadata, readers
from system_support import GOLDEN

BIN = Path(sys.executable).parent
INFO = [sys.executable, "-m", "smooth_constraint_control.recording.info"]
SOURCE = GOLDEN / "e2_jump"


def _flip(data: bytes) -> bytes:
    out, rnd = bytearray(data), random.Random(1)
    for i in rnd.sample(range(len(data) // 4, 3 * len(data) // 4), 200):
        out[i] ^= 0xFF
    return bytes(out)


DAMAGE = {
    "flipped": (_flip, "damaged chunk(s), the first at byte", True),
    "empty": (lambda data: b"", "missing or empty MCAP file", False),
    "garbage": (lambda data: random.Random(2).randbytes(50_000), "damaged at byte 0", False),
    "cut": (lambda data: data[:len(data) // 2], "truncated or damaged at byte", True),
}


def _damaged_copy(tmp_path: Path, case: str) -> tuple[Path, Path]:
    bag = tmp_path / case
    shutil.copytree(SOURCE, bag)
    mcap = metadata.mcap_files(bag)[0]
    mcap.write_bytes(DAMAGE[case][0](mcap.read_bytes()))
    return bag, mcap


def _run(cmd) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONUNBUFFERED": "1"})


@pytest.mark.parametrize("case", DAMAGE)
def test_damaged_bag_is_named_with_its_offset_and_the_way_out(tmp_path, case):
    bag, mcap = _damaged_copy(tmp_path, case)
    _, what, recoverable = DAMAGE[case]
    hint = "info reindex" if recoverable else "nothing to recover"
    for cmd in (INFO + ["info", str(bag)],
                [str(BIN / "bag_player"), "--ros-args", "-p", f"bag:={bag}", "-p", "rate:=0.0"]):
        res = _run(cmd)
        out = res.stdout + res.stderr
        assert res.returncode == 1, (cmd, out)
        assert "Traceback" not in out, out
        lines = [line for line in out.splitlines() if str(mcap) in line]
        assert len(lines) == 1 and what in lines[0] and hint in lines[0], out


@pytest.mark.parametrize("case", DAMAGE)
def test_reindex_recovers_the_intact_chunks_or_leaves_the_files(tmp_path, case):
    bag, mcap = _damaged_copy(tmp_path, case)
    damaged = mcap.read_bytes()
    res = _run(INFO + ["reindex", str(bag)])
    if not DAMAGE[case][2]:
        assert res.returncode == 1 and "nothing could be recovered" in res.stderr + res.stdout
        assert mcap.read_bytes() == damaged and sorted(os.listdir(bag)) == sorted(os.listdir(SOURCE))
        return
    assert res.returncode == 0, res.stdout + res.stderr
    assert Path(f"{mcap}.truncated").read_bytes() == damaged      # the damaged file kept aside
    assert _run(INFO + ["info", str(bag)]).returncode == 0
    original = collections.defaultdict(list)     # (topic, log time): messages (not unique)
    for topic, msgs in readers.read_mcap(SOURCE).items():
        for t, msg in msgs:
            original[topic, t].append(readers.to_plain(msg))
    recovered = [((topic, t), readers.to_plain(msg))
                 for topic, msgs in readers.read_mcap(bag).items() for t, msg in msgs]
    assert 0 < len(recovered) < sum(map(len, original.values()))
    assert all(msg in original[key] for key, msg in recovered)
