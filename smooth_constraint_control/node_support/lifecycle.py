"""What every node of the package shares: parameter declaration with descriptors, and main().

The only module of the shared package that imports rclpy; the node modules use it so that each
node file only converts messages, calls its core and publishes (see ros2/demos).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

#: [s] at most this long, in all, for the last samples of a stopping node to be acknowledged
#: (a recorder on a loaded machine can lag by seconds; a caught-up one acknowledges at once)
ACK_TIMEOUT = 10.0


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


def wait_for_acks(node: Node, timeout: float = ACK_TIMEOUT) -> bool:
    """Let every publisher's samples reach their (reliable) subscribers before the node goes.

    A DDS writer destroyed with samples not yet acknowledged drops them: a node that exits right
    after its last publish (sim_bridge at the scenario's end, while the recorder is still behind)
    would leave the bag short of the run's last messages.
    True if all were acknowledged within ``timeout`` (in all); best-effort ones count as done."""
    if not node.context.ok():
        return False
    deadline = time.monotonic() + timeout
    done = True
    for pub in list(node.publishers):
        left = max(deadline - time.monotonic(), 0.0)
        try:
            done &= bool(pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))))
        except Exception:  # noqa: BLE001 - a publisher already gone: nothing left to deliver
            done = False
    return done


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
