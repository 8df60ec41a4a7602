"""Throughput of the bag code (smooth_constraint_control.recording) on 7-joint JointStates:
write, raw read, decoded read by each reader, scan + reindex of a truncated copy.

    .venv/bin/python benchmarks/bag_throughput.py [--messages 20000]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from smooth_constraint_control.recording.definitions import typestore
from smooth_constraint_control.recording.readers import iter_raw, read_mcap, read_rosbags
from smooth_constraint_control.recording.recovery import reindex
from smooth_constraint_control.recording.writer import BagWriter

def benchmark(folder: Path | str, n: int = 20000, chunk_size: int = 256 * 1024) -> dict:
    """Throughput of this module on ``n`` 7-joint JointState messages (CDR from the rosbags
    serializer): write, raw read, decoded read by each reader, scan + reindex of a truncated
    copy. Returns {step: messages per second}."""
    store = typestore()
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=20000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for step, value in benchmark(tmp, args.messages).items():
            print(f"{step:<40} {value:12.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
