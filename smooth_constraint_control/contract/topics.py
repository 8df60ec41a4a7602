"""The topic contract (DESIGN.md, "Topic contract") in one place: default name -> message type.

Imports no rclpy and no message package: the types are ROS interface names
(``pkg/msg/Type``); :func:`message_class` imports the Python class when a node needs it. The
recorder records :data:`RECORDED_TOPICS` by default, the player and the nodes look names and
types up here instead of repeating string literals. The names are the resolved defaults
(``/joint_states``); a node creates its endpoints with :func:`relative` names, so that a
namespace (``--ros-args -r __ns:=/arm``) moves them all.
"""

from __future__ import annotations

import importlib
import re
from functools import cached_property
from types import MappingProxyType
from typing import Mapping

from .errors import ConfigError

CLOCK = "/clock"
JOINT_STATES = "/joint_states"
EFFORT_COMMANDS = "/effort_controller/commands"
CONTACT_WRENCH = "/contact_wrench"
OBSTACLE_PREVIEW = "/constraints/obstacle_preview"
FORCE_LIMIT_PREVIEW = "/constraints/force_limit_preview"
SMOOTHED_OBSTACLES = "/constraints/smoothed_obstacles"
SMOOTHED_OBSTACLE_RADII = "/constraints/smoothed_obstacle_radii"
SMOOTHED_FORCE_LIMITS = "/constraints/smoothed_force_limits"
MARKERS = "/constraints/markers"
#: the robot's links as markers (sim_bridge, ``markers_rate`` Hz of sim time): a viewer draws
#: the arm from a bag without /tf or a robot description
ROBOT_MARKERS = "/robot_markers"
CONTROLLER_DIAGNOSTICS = "/whole_body_controller/diagnostics"
SIM_DIAGNOSTICS = "/sim_bridge/diagnostics"
#: the message of the sim's last diagnostics, published right after its final state (the
#: launcher takes its arrival as the end of the run's loop)
SIM_FINISHED = "scenario finished"
SMOOTHER_DIAGNOSTICS = "/constraint_smoother/diagnostics"

#: Every topic of the contract (and the sim's and the smoother's diagnostics) -> its ROS type.
TOPIC_TYPES: Mapping[str, str] = MappingProxyType({
    CLOCK: "rosgraph_msgs/msg/Clock",
    JOINT_STATES: "sensor_msgs/msg/JointState",
    EFFORT_COMMANDS: "std_msgs/msg/Float64MultiArray",
    CONTACT_WRENCH: "geometry_msgs/msg/WrenchStamped",
    OBSTACLE_PREVIEW: "trajectory_msgs/msg/MultiDOFJointTrajectory",
    FORCE_LIMIT_PREVIEW: "trajectory_msgs/msg/JointTrajectory",
    SMOOTHED_OBSTACLES: "trajectory_msgs/msg/MultiDOFJointTrajectory",
    SMOOTHED_OBSTACLE_RADII: "trajectory_msgs/msg/JointTrajectory",
    SMOOTHED_FORCE_LIMITS: "trajectory_msgs/msg/JointTrajectory",
    MARKERS: "visualization_msgs/msg/MarkerArray",
    ROBOT_MARKERS: "visualization_msgs/msg/MarkerArray",
    CONTROLLER_DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    SIM_DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    SMOOTHER_DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
})

#: What the recorder subscribes to by default: the whole contract, in the table's order.
RECORDED_TOPICS: tuple[str, ...] = tuple(TOPIC_TYPES)


def relative(topic: str) -> str:
    """The name a node creates its endpoint with: relative (``joint_states``), so that a node
    started in a namespace uses ``/<ns>/joint_states``; without one it resolves to the contract's
    name. ``/clock`` stays absolute (sim time is global, as in every ROS 2 node)."""
    return topic if topic == CLOCK else topic.lstrip("/")


def message_type(topic: str) -> str | None:
    """The contract's interface type of ``topic`` (``pkg/msg/Type``); None if not in it."""
    return TOPIC_TYPES.get(topic)


def split_type(type_name: str) -> tuple[str, str, str]:
    """``"pkg/msg/Type"`` -> ``("pkg", "msg", "Type")``; ValueError for any other form."""
    parts = type_name.split("/")
    if len(parts) == 2:  # "pkg/Type", the ROS 1 / MCAP short form
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts) or parts[1] != "msg":
        raise ValueError(f"{type_name!r} is not a message type of the form pkg/msg/Type")
    return parts[0], parts[1], parts[2]


def message_class(type_name: str) -> type:
    """Import the Python class of a ROS message type (``"sensor_msgs/msg/JointState"``).

    Raises ValueError if the name is malformed, ImportError/AttributeError naming the type if
    its package is not installed.
    """
    pkg, sub, name = split_type(type_name)
    try:
        module = importlib.import_module(f"{pkg}.{sub}")
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise ImportError(f"message type {type_name!r} is not installed: {exc}") from exc


# -- start gates (sim_bridge before step 0, constraint_smoother before its first answer) -----
NODE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*$")
#: the description of the smoother's and the controller's ``start_gate`` parameter
START_GATE_TEXT = ("before the first {what} wait (at most 5 s) until, for each entry "
                   "'topic=node+node' of {topics}, these nodes' subscriptions are in the graph "
                   "and every one there is matched (system.description writes it); [''] = "
                   "every subscription the graph shows, at most 2 s")


def parse_start_gate(entries) -> dict[str, int | tuple[str, ...]]:
    """``["clock=3", "joint_states=recorder+whole_body_controller"]`` -> {"clock": 3,
    "joint_states": ("recorder", "whole_body_controller")}; ``[""]`` -> {}."""
    out: dict[str, int | tuple[str, ...]] = {}
    for entry in entries:
        if entry == "":
            continue
        topic, sep, want = str(entry).rpartition("=")
        names = tuple(want.split("+"))
        if not sep or not topic.strip("/") or not (
                want.isdigit() or all(NODE_NAME.match(n) for n in names)):
            raise ConfigError(f"start_gate entry {entry!r}: expected 'topic=N' or "
                              "'topic=node+node'")
        out[topic] = int(want) if want.isdigit() else names
    return out


class StartGateConfig:
    """A node config's ``gate``: its ``start_gate`` parameter parsed (once: the nodes ask at
    every answer); ``check_start_gate`` is the check of its ``check``."""

    @cached_property
    def gate(self) -> dict[str, int | tuple[str, ...]]:
        return parse_start_gate(self.start_gate)

    def check_start_gate(self) -> None:
        parse_start_gate(self.start_gate)
