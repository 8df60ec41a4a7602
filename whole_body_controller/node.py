"""The `whole_body_controller` node (minimal: declares its parameters and spins; the whole_body_controller issue fills it)."""

from __future__ import annotations

import sys

from rclpy.node import Node

from smooth_constraint_control.node_support import Param, declare_parameters, run_node

PARAMS = [
    Param("robot_description_file", "", "URDF path; empty = the package's KUKA LWR 4+"),
]


class WholeBodyControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("whole_body_controller")
        self.params = declare_parameters(self, PARAMS)
        self.get_logger().info("whole_body_controller started")


def main(args=None) -> int:
    return run_node(WholeBodyControllerNode, args)


if __name__ == "__main__":
    sys.exit(main())
