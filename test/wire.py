"""What an rclpy raw subscription receives for each payload published (a message object or
serialized bytes) on one topic of a private context: the bytes on the wire (tests of the codecs)."""

from __future__ import annotations

import time


def wire_bytes(msg_type, payloads, topic: str = "codec_wire", timeout: float = 20.0) -> list[bytes]:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("codec_wire_test", context=ctx)
        got: list[bytes] = []
        node.create_subscription(msg_type, topic, got.append, 100, raw=True)
        pub = node.create_publisher(msg_type, topic, 100)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + timeout
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        for p in payloads:
            pub.publish(p)
        while len(got) < len(payloads) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    assert len(got) == len(payloads), f"{len(got)} of {len(payloads)} received"
    return got
