"""A node's start gate: what must be matched in the graph before it starts (the sim's step 0).

An entry names a topic of one of the node's own publishers (or subscriptions) and either a count
N (at least N matched subscriptions, resp. publishers) or node names (each of them has an
endpoint on the topic in the graph, and every endpoint there is matched: messages sent now reach
all of them). Named entries are what ``system.description`` writes: a count could be met by a
foreign ``ros2 topic echo`` while the controller is not matched yet.
"""

from __future__ import annotations

import time
from typing import Mapping, Sequence

from rclpy.node import Node

from smooth_constraint_control.contract.errors import ConfigError


class StartGate:
    """``missing()``: the conditions not met yet, as text (empty: open)."""

    def __init__(self, node: Node, publishers: Sequence, subscriptions: Sequence,
                 entries: Mapping[str, int | tuple[str, ...]]):
        self._node = node
        own = {p.topic_name: ("pub", p) for p in publishers}
        own.update({s.topic_name: ("sub", s) for s in subscriptions})
        self._checks = []
        unknown = []
        for topic, want in entries.items():
            resolved = node.resolve_topic_name(topic)
            if resolved not in own:
                unknown.append(topic)
                continue
            kind, endpoint = own[resolved]
            self._checks.append((resolved, kind, endpoint, want))
        if unknown:
            raise ConfigError(f"start_gate: {unknown} are not topics of {node.get_name()} "
                             f"(its topics: {sorted(own)})")

    def _peers(self, topic: str, kind: str) -> list:
        if kind == "pub":    # our publisher: the subscriptions in the graph
            return self._node.get_subscriptions_info_by_topic(topic)
        return self._node.get_publishers_info_by_topic(topic)

    def missing(self) -> list[str]:
        out = []
        ns = self._node.get_namespace()
        for topic, kind, endpoint, want in self._checks:
            matched = (endpoint.get_subscription_count() if kind == "pub"
                       else endpoint.get_publisher_count())
            role = "subscriptions" if kind == "pub" else "publishers"
            if isinstance(want, int):
                if matched < want:
                    out.append(f"{want} matched {role} on {topic} ({matched})")
                continue
            peers = self._peers(topic, kind)
            absent = sorted(set(want) - {i.node_name for i in peers if i.node_namespace == ns})
            if absent:
                out.append(f"{'/'.join(absent)} on {topic}")
            elif matched < len(peers):
                out.append(f"{len(peers) - matched} of the {role} on {topic} to be matched")
        return out


def await_readers(node: Node, publishers: Sequence, entries: Mapping[str, int | tuple[str, ...]],
                  gate_timeout: float = 5.0, graph_timeout: float = 2.0) -> list[str]:
    """Before a node's first message (lockstep or real time: the sim's step 0 awaits it in both):
    until its ``publishers`` reach their readers —
    with ``entries`` (a ``start_gate`` naming them) the :class:`StartGate` of those, at most
    ``gate_timeout`` s; without, every subscription the graph shows on each, at most
    ``graph_timeout`` s. A message sent before a subscription is matched is lost (volatile):
    the sim's own gate sees only its topics, not the smoother's or the controller's. What is
    still missing after the timeout (empty: all matched)."""
    if entries:
        missing, timeout = StartGate(node, publishers, [], entries).missing, gate_timeout
    else:
        def missing() -> list[str]:
            return [p.topic_name for p in publishers if p.get_subscription_count()
                    < len(node.get_subscriptions_info_by_topic(p.topic_name))]
        timeout = graph_timeout
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and node.context.ok():
        if not missing():
            return []
        time.sleep(0.005)
    return missing()


class ReadersGate:
    """:func:`await_readers` once, before a node's first message (the smoother's first answer,
    the controller's first command); later calls return at once."""

    def __init__(self, node: Node, publishers: Sequence):
        self._node, self._publishers = node, list(publishers)
        self.passed = False

    def wait(self, entries: Mapping[str, int | tuple[str, ...]]) -> list[str]:
        """What was still missing when the first wait ended (empty: all matched, or not the
        first); a gate that names a topic the node does not publish is reported there, not
        raised from the node's callback."""
        if self.passed:
            return []
        self.passed = True
        try:
            return await_readers(self._node, self._publishers, entries)
        except ConfigError as exc:     # a gate naming a topic the node does not publish
            return [f"start_gate not applied ({exc})"]
