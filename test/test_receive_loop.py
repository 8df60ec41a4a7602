"""node_support.receive_loop.ReceiveLoop: the 1 ms path's messages at every pass; the rest
(parameter services) in slow passes, one node at a time, run only in a wait with room for one
(the sim's real-time loop waits for its deadline: a 0.3-1 ms pass there was an overrun), and run
anyway once ``SLOW_MAX_DELAY`` overdue, so ``ros2 param`` still gets its answer."""

from __future__ import annotations

import threading
import time

import pytest

pytest.importorskip("rclpy")
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from smooth_constraint_control.node_support import receive_loop  # noqa: E402
from smooth_constraint_control.node_support.receive_loop import ReceiveLoop  # noqa: E402


@pytest.fixture
def nodes():
    ctx = Context()
    rclpy.init(context=ctx)
    made = []

    def make(name, **kw):
        node = rclpy.create_node(name, context=ctx, **kw)
        made.append(node)
        return node
    yield make
    for node in made:
        node.destroy_node()
    rclpy.try_shutdown(context=ctx)


def _counting(loop):
    passes = []
    run = loop._run_slow

    def counted(executor):
        passes.append((time.monotonic(), executor))
        return run(executor)
    loop._run_slow = counted
    return passes


def test_slow_passes_wait_for_room_take_turns_and_run_when_long_overdue(nodes, monkeypatch):
    monkeypatch.setattr(receive_loop, "SLOW_MAX_DELAY", 0.3)
    a, b, talker = nodes("loop_a"), nodes("loop_b"), nodes("talker")
    got = []
    a.create_subscription(Float64, "/rl_test", lambda m: got.append(m.data), 10)
    pub = talker.create_publisher(Float64, "/rl_test", 10)
    loop = ReceiveLoop([a, b], slow_period=0.02)
    passes = _counting(loop)
    try:
        for _ in range(3):                          # room: each node's pass in turn
            loop.spin_once(0.05)
        assert [e for _, e in passes[:2]] == loop._slow[:2] and loop.slow_cost > 0
        loop.slow_cost = 0.05                       # as if a pass had taken 50 ms
        start, n = time.monotonic(), len(passes)
        while time.monotonic() - start < 0.2:       # waits of 1 ms: no room, not yet overdue
            pub.publish(Float64(data=1.0))
            loop.spin_once(0.001)
        assert len(passes) == n, "a slow pass ran in a wait without room for it"
        assert got, "the 1 ms path's messages stopped with the slow pass deferred"
        while time.monotonic() - start < 0.6:
            loop.spin_once(0.001)
        assert len(passes) > n, "a slow pass overdue by SLOW_MAX_DELAY did not run"
        assert passes[n][0] - start >= 0.3 - 0.02
    finally:
        loop.close()


def test_a_parameter_request_is_answered_by_a_loop_of_short_waits(nodes):
    """A loop spun only with 1 ms waits (no room once a pass is measured) still answers
    `ros2 param get` within SLOW_MAX_DELAY or so."""
    node = nodes("with_param")
    node.declare_parameter("gain", 2.5)
    loop = ReceiveLoop([node], slow_period=0.05)
    loop.spin_once(0.05)
    loop.slow_cost = 1.0                    # never room in a 1 ms wait
    client_node = nodes("param_client")
    client = AsyncParameterClient(client_node, "with_param")
    helper = SingleThreadedExecutor(context=client_node.context)
    helper.add_node(client_node)
    stop = threading.Event()

    def spin_client():
        while not stop.is_set():
            helper.spin_once(0.01)
    spinner = threading.Thread(target=spin_client)
    spinner.start()
    try:
        assert client.wait_for_services(5.0), "the node's parameter services are not in the graph"
        future = client.get_parameters(["gain"])
        start = time.monotonic()
        while not future.done() and time.monotonic() - start < 5.0:
            loop.spin_once(0.001)
        assert future.done(), "no answer to the parameter request"
        assert future.result().values[0].double_value == 2.5
        assert time.monotonic() - start < receive_loop.SLOW_MAX_DELAY + 1.0
    finally:
        stop.set()
        spinner.join()
        helper.shutdown(timeout_sec=0)
        loop.close()


def test_a_flooded_subscription_does_not_starve_the_others(nodes):
    """A backlog on one topic is taken DRAIN_LIMIT messages per wait, in order: a message on
    another topic is handled in the same pass, and the backlog is all taken in the next ones."""
    node, talker = nodes("listener"), nodes("flooder")
    flood, other = [], []
    node.create_subscription(Float64, "/rl_flood", lambda m: flood.append(m.data), 100)
    node.create_subscription(Float64, "/rl_other", lambda m: other.append(m.data), 10)
    pub_flood = talker.create_publisher(Float64, "/rl_flood", 100)
    pub_other = talker.create_publisher(Float64, "/rl_other", 10)
    loop = ReceiveLoop([node])
    try:
        deadline = time.monotonic() + 5.0
        while (pub_flood.get_subscription_count() < 1 or pub_other.get_subscription_count() < 1) \
                and time.monotonic() < deadline:
            time.sleep(0.01)
        n = 3 * receive_loop.DRAIN_LIMIT + 1
        for i in range(n):
            pub_flood.publish(Float64(data=float(i)))
        pub_other.publish(Float64(data=-1.0))
        time.sleep(0.2)                              # delivered (same process)
        loop.spin_once(0.1)
        assert other == [-1.0] and 0 < len(flood) <= receive_loop.DRAIN_LIMIT
        for _ in range(10):
            loop.spin_once(0.01)
        assert flood == [float(i) for i in range(n)]
    finally:
        loop.close()


def test_a_slow_callback_does_not_count_as_the_slow_passs_cost(nodes):
    """A parameter change whose callback takes 50 ms: the pass's cost stays what the pass itself
    takes (else every later pass would wait for a long-overdue slot)."""
    node = nodes("slow_param")
    node.declare_parameter("gain", 1.0)

    def slow(_params):
        time.sleep(0.05)
        from rcl_interfaces.msg import SetParametersResult
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(slow)
    loop = ReceiveLoop([node], slow_period=0.01)
    client_node = nodes("slow_param_client")
    client = AsyncParameterClient(client_node, "slow_param")
    helper = SingleThreadedExecutor(context=client_node.context)
    helper.add_node(client_node)
    try:
        assert client.wait_for_services(5.0)
        from rclpy.parameter import Parameter
        future = client.set_parameters([Parameter("gain", value=2.0)])
        start = time.monotonic()
        while not future.done() and time.monotonic() - start < 5.0:
            loop.spin_once(0.2)
            helper.spin_once(0.01)
        assert future.done() and future.result().results[0].successful
        assert node.get_parameter("gain").value == 2.0
        assert loop.slow_cost < 0.04, loop.slow_cost
    finally:
        helper.shutdown(timeout_sec=0)
        loop.close()
