"""Bring up the simulated system on a ROS 2 Jazzy install: sim_bridge, constraint_smoother,
whole_body_controller, each with its config/*.yaml and use_sim_time.

    ros2 launch smooth_constraint_control bringup.launch.py
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "smooth_constraint_control"


def generate_launch_description():
    share = get_package_share_directory(PACKAGE)
    use_sim_time = LaunchConfiguration("use_sim_time")

    def node(executable, config):
        return Node(
            package=PACKAGE,
            executable=executable,
            name=executable,
            output="screen",
            parameters=[os.path.join(share, "config", config), {"use_sim_time": use_sim_time}],
        )

    return LaunchDescription([
        DeclareLaunchArgument("use_sim_time", default_value="true",
                              description="use /clock from sim_bridge"),
        node("sim_bridge", "sim_bridge.yaml"),
        node("constraint_smoother", "smoother.yaml"),
        node("whole_body_controller", "controller.yaml"),
    ])
