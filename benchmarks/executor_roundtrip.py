"""Two-process rclpy round trip (JointState out, Float64MultiArray back, reliable, depth 10) with
the echo process spinning rclpy's ``SingleThreadedExecutor`` or ``EventsExecutor``
(``rclpy.experimental``): the lockstep hop the system makes twice per step. Median / p99 [µs],
or "no reply" when the echo never answers within the timeout.

    .venv/bin/python benchmarks/executor_roundtrip.py [--n 2000]

Its own ROS domain (random) and localhost discovery; the echo process is stopped at the end.
"""

from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import threading
import time

import numpy as np

from timing import stop_child

ECHO = r"""
import sys, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
rclpy.init()
node = rclpy.create_node("roundtrip_echo")
qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
pub = node.create_publisher(Float64MultiArray, "/roundtrip/pong", qos)
node.create_subscription(JointState, "/roundtrip/ping",
                         lambda m: pub.publish(Float64MultiArray(data=list(m.position))), qos)
if sys.argv[1] == "events":
    from rclpy.experimental.events_executor import EventsExecutor
    ex = EventsExecutor()
else:
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor()
ex.add_node(node)
try:
    ex.spin()
except BaseException:
    pass
"""


def measure(kind: str, n: int, timeout: float = 2.0) -> dict:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    echo = subprocess.Popen([sys.executable, "-c", ECHO, kind], env=os.environ.copy(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("roundtrip_ping", context=ctx)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        got = threading.Event()
        node.create_subscription(Float64MultiArray, "/roundtrip/pong", lambda m: got.set(), qos)
        pub = node.create_publisher(JointState, "/roundtrip/ping", qos)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        spin = threading.Thread(target=lambda: _spin(ex, ctx), daemon=True)
        spin.start()
        deadline = time.monotonic() + 20.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        samples = []
        msg = JointState(position=[0.0] * 7)
        for _ in range(n):
            got.clear()
            t0 = time.perf_counter()
            pub.publish(msg)
            if not got.wait(timeout):
                break
            samples.append(time.perf_counter() - t0)
        if not samples:
            return {"executor": kind, "replies": 0, "result": f"no reply within {timeout} s"}
        us = 1e6 * np.array(samples)
        return {"executor": kind, "replies": len(samples), "median_us": float(np.median(us)),
                "p99_us": float(np.percentile(us, 99))}
    finally:
        stop_child(echo)
        rclpy.try_shutdown(context=ctx)


def _spin(ex, ctx) -> None:
    try:
        while ctx.ok():
            ex.spin_once(timeout_sec=0.05)
    except Exception:  # noqa: BLE001 - the context went down under the spin
        pass


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000)
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(101, 200)))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    print("| echo executor | replies | median [µs] | p99 [µs] |")
    print("|---|---|---|---|")
    for kind in ("single", "events"):
        r = measure(kind, args.n)
        if "median_us" in r:
            print(f"| {kind} | {r['replies']} | {r['median_us']:.0f} | {r['p99_us']:.0f} |")
        else:
            print(f"| {kind} | 0 | {r['result']} | - |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
