"""What a node sees of the ROS graph around it: who else publishes on the topics it consumes.

DDS lets any participant of the domain publish on any topic; nothing in the wheels' Fast DDS
(built without its security plugins) can stop a second publisher. What a node can do is see it:
:class:`PublisherWatch` names every topic the node consumes that has more than one publisher
(a second ``/constraints/smoothed_obstacles``, a second commander of the arm), so the node reports
it as an ERROR instead of taking whichever message is newest.
"""

from __future__ import annotations

from typing import Sequence

from rclpy.node import Node


def publisher_names(node: Node, topic: str) -> list[str]:
    """The fully qualified names of the nodes publishing on ``topic`` (one entry per publisher)."""
    out = []
    for info in node.get_publishers_info_by_topic(topic):
        ns = info.node_namespace.rstrip("/")
        out.append(f"{ns}/{info.node_name}")
    return sorted(out)


class PublisherWatch:
    """More than one publisher on any of ``subscriptions``' topics, as messages."""

    def __init__(self, node: Node, subscriptions: Sequence):
        self._node = node
        self._topics = [s.topic_name for s in subscriptions]   # resolved (namespace applied)

    def conflicts(self) -> list[str]:
        """One message per topic with two or more publishers, naming them."""
        out = []
        for topic in self._topics:
            names = publisher_names(self._node, topic)
            if len(names) > 1:
                out.append(f"{len(names)} publishers on {topic}: {', '.join(names)}; a node "
                           "consuming it cannot tell whose messages it takes")
        return out
