"""The `sim_bridge` node (minimal: declares its parameters and spins; the sim_bridge issue fills it)."""

from __future__ import annotations

import sys

from rclpy.node import Node

from smooth_constraint_control.node_support import Param, declare_parameters, run_node

PARAMS = [
    Param("robot_description_file", "", "URDF path; empty = the package's KUKA LWR 4+"),
]


class SimBridgeNode(Node):
    def __init__(self) -> None:
        super().__init__("sim_bridge")
        self.params = declare_parameters(self, PARAMS)
        self.get_logger().info("sim_bridge started")


def main(args=None) -> int:
    return run_node(SimBridgeNode, args)


if __name__ == "__main__":
    sys.exit(main())
