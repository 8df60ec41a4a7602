"""Shared pieces of the system tests (test/test_system_*.py): node command lines with a scenario's
parameters, an in-test ROS participant that publishes and listens, bag views by header stamp, and
the orphan check over /proc."""

from __future__ import annotations

import collections
import os
import re
import sys
import threading
import time
from pathlib import Path

import numpy as np
import yaml

from conftest import REPO
from smooth_constraint_control.contract import topics as contract
from smooth_constraint_control.contract.command_msgs import command_from_msg
from smooth_constraint_control.recording import metadata as _metadata
from smooth_constraint_control.system.description import describe
from smooth_constraint_control.system.launcher import param_files
from smooth_constraint_control.system.processes import node_command

PY = sys.executable
RUN = [PY, "-m", "smooth_constraint_control.system.run"]
GOLDEN = REPO / "test" / "golden"
NS = 1_000_000_000


def golden_manifest() -> dict:
    return yaml.safe_load((GOLDEN / "manifest.yaml").read_text())


def node_cmd(node: str, scenario_file, directory: Path, *, method=None, duration=None,
             mode="lockstep", sets=None, params=()) -> list[str]:
    """The command line run.py would use for ``node`` in this scenario (the system without a
    recorder: the sim's start gate waits for the smoother and the controller), plus ``-p``
    ``params``."""
    system = describe(scenario_file, method=method, sets=sets, duration=duration, mode=mode)
    extra = []
    for prm in params:
        extra += ["-p", prm]
    return node_command(node, param_files(system, directory)[node], extra)


def read_mcap(bag: Path, topics) -> dict:
    """{topic: [(log_time, message)]} decoded by mcap + mcap_ros2 (not the series' rosbags path)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out = {t: [] for t in topics}
    for path in _metadata.mcap_files(bag):
        with open(path, "rb") as f:
            for _, channel, message, decoded in make_reader(
                    f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=list(topics)):
                out[channel.topic].append((message.log_time, decoded))
    return out


def stamp_ns(stamp) -> int:
    return int(stamp.sec) * NS + int(stamp.nanosec)


def commands_by_stamp(messages, n_joints: int = 7) -> dict[int, list[np.ndarray]]:
    """{label stamp [ns]: [τ, ...]} of /effort_controller/commands (any reader's messages)."""
    out: dict[int, list] = collections.defaultdict(list)
    for _, msg in messages:
        tau, stamp = command_from_msg(msg, n_joints)
        assert stamp is not None, "a command without its lockstep label"
        out[round(stamp * NS)].append(tau)
    return out


def diagnostic(msg) -> dict:
    """A DiagnosticArray's first status as {level, message, key: value, ...}."""
    st = msg.status[0]
    level = st.level[0] if isinstance(st.level, bytes) else int(st.level)
    return {"level": level, "message": st.message, **{kv.key: kv.value for kv in st.values}}


def sim_time(p: "Participant") -> float:
    """The last /clock the participant received [s]; -1 before the first."""
    clocks = p.got[contract.CLOCK]
    return stamp_ns(clocks[-1].clock) / NS if clocks else -1.0


def header_stamps(messages) -> list[int]:
    return [stamp_ns(m.header.stamp) for _, m in messages]


def processes_mentioning(marker: str) -> list[str]:
    """Command lines of live processes that contain ``marker`` (e.g. a run's log folder)."""
    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as fh:
                cmd = fh.read().replace(b"\0", b" ").decode(errors="replace")
            with open(f"/proc/{pid}/stat") as fh:
                state = fh.read().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if marker in cmd and state != "Z":
            found.append(f"{pid}: {cmd}")
    return found


def real_time_factor(output: str) -> float:
    m = re.search(r"real-time factor (\d+\.\d+)", output)
    return float(m.group(1)) if m else float("nan")


class ThreadedParticipant:
    """An in-test ROS participant: its own rclpy Context and node, a SingleThreadedExecutor
    spinning in a daemon thread (from :meth:`start`), and :meth:`close` that stops all of it
    (also as a context manager). Subclasses create their endpoints on ``self.node``, then start."""

    def __init__(self, name: str, **node_kwargs):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self._rclpy = rclpy
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node(name, context=self.ctx, **node_kwargs)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)

    def start(self):
        self.thread.start()
        return self

    def _spin(self):
        try:
            while self.ctx.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except Exception:  # noqa: BLE001 - shut down while spinning
            pass

    def close(self):
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.ctx)
        if self.thread.is_alive():
            self.thread.join(5.0)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class Participant(ThreadedParticipant):
    """Publishers of the contract's types, subscriptions that store what arrives (deep,
    reliable) and wake waiters."""

    def __init__(self, name: str = "system_test"):
        super().__init__(name, start_parameter_services=False)
        self.got: dict[str, list] = collections.defaultdict(list)
        self.cond = threading.Condition()
        self.pubs = {}
        self.start()

    @staticmethod
    def qos(depth: int = 1000):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)

    def listen(self, topic: str, raw: bool = False, depth: int = 1000) -> None:
        """Store every message of ``topic``; ``depth``: the reader's history, which must hold
        what arrives while this participant's thread is behind (a test that counts every
        message of a 1 kHz topic on a loaded machine wants more than 1 s of it)."""
        cls = contract.message_class(contract.TOPIC_TYPES[topic])

        def store(msg, topic=topic):
            with self.cond:
                self.got[topic].append(msg)
                self.cond.notify_all()
        self.node.create_subscription(cls, topic, store, self.qos(depth), raw=raw)

    def publisher(self, topic: str):
        if topic not in self.pubs:
            cls = contract.message_class(contract.TOPIC_TYPES[topic])
            self.pubs[topic] = self.node.create_publisher(cls, topic, self.qos())
        return self.pubs[topic]

    def wait(self, predicate, timeout: float):
        """Wait until ``predicate()`` (called under the lock) is truthy; its last value."""
        deadline = time.monotonic() + timeout
        with self.cond:
            while True:
                value = predicate()
                remaining = deadline - time.monotonic()
                if value or remaining <= 0:
                    return value
                self.cond.wait(min(remaining, 0.1))

    def wait_matched(self, subscribers: dict[str, int], publishers: dict[str, int] | None = None,
                     timeout: float = 30.0) -> bool:
        """Until own publishers / subscriptions are matched to at least N peers each."""
        deadline = time.monotonic() + timeout
        subs = {s.topic_name: s for s in self.node.subscriptions}
        while time.monotonic() < deadline:
            ok = all(self.publisher(t).get_subscription_count() >= n for t, n in subscribers.items())
            ok = ok and all(subs[t].get_publisher_count() >= n for t, n in (publishers or {}).items())
            if ok:
                return True
            time.sleep(0.02)
        return False

