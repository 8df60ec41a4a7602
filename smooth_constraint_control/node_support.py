"""What every node of the package shares: parameter declaration with descriptors, and main().

The only module of the shared package that imports rclpy; the node modules use it so that each
node file only converts messages, calls its core and publishes (see ros2/demos).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


@dataclass(frozen=True)
class Param:
    """One ROS parameter: name, default (its type is the parameter's type), description, range."""

    name: str
    default: Any
    description: str
    min: float | None = None
    max: float | None = None
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.min is not None or self.max is not None:
            lo = self.min if self.min is not None else -sys.float_info.max
            hi = self.max if self.max is not None else sys.float_info.max
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
            elif isinstance(self.default, float):
                d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi))]
        return d


def declare_parameters(node: Node, params: Sequence[Param]) -> dict[str, Any]:
    """Declare each parameter with its descriptor; return {name: value} (YAML overrides applied)."""
    values = {}
    for p in params:
        values[p.name] = node.declare_parameter(p.name, p.default, p.descriptor()).value
    return values


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """rclpy.init, build the node, spin until Ctrl-C / shutdown, clean up; return the exit code."""
    rclpy.init(args=args)
    node = None
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
