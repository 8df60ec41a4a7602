"""Bring up the simulated system on a ROS 2 Jazzy install: sim_bridge, constraint_smoother,
whole_body_controller and (with ``bag:=``) the recorder, each with its config/*.yaml, the
scenario's overrides and use_sim_time; the launch ends when the scenario ends.

    ros2 launch smooth_constraint_control bringup.launch.py scenario:=e2_obstacle.yaml \\
        method:=mpc_dynamic bag:=results/e2_iv [duration:=4.3] [mode:=realtime]

The same processes and parameters as the pip path's ``python -m smooth_constraint_control.system.run``
(the overrides come from the same ``run_config.node_overrides``); docs/system.md. One
difference: run.py also gates the sim's step 0 on every subscriber being matched
(``wait_subscribers``), which a launch file cannot count before the nodes exist; here the sim
waits for its default peers (a command publisher, a /joint_states and a preview subscriber).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "smooth_constraint_control"


def _plain(value):
    """Numpy values and tuples as plain launch parameter values."""
    if hasattr(value, "tolist"):
        value = value.tolist()
    return list(value) if isinstance(value, tuple) else value


def _nodes(context):
    from smooth_constraint_control.system.run_config import NODE_CONFIG, node_overrides, scenario_for_run

    def arg(name):
        return LaunchConfiguration(name).perform(context)

    share = get_package_share_directory(PACKAGE)
    duration = float(arg("duration")) if arg("duration") else None
    scenario = scenario_for_run(arg("scenario"), duration)
    overrides = node_overrides(scenario, {}, arg("method") or None, duration=duration,
                               mode=arg("mode"))
    actions = []
    if arg("bag"):
        actions.append(Node(package=PACKAGE, executable="recorder", name="recorder",
                            output="screen",
                            parameters=[{"output": arg("bag"), "use_sim_time": True}]))
    sim = None
    for executable, config in NODE_CONFIG.items():
        params = [os.path.join(share, "config", config),
                  {k: _plain(v) for k, v in overrides[executable].items()}]
        if executable != "sim_bridge":
            params.append({"use_sim_time": True})
        node = Node(package=PACKAGE, executable=executable, name=executable, output="screen",
                    parameters=params)
        if executable == "sim_bridge":
            sim = node
        actions.append(node)
    # the sim exits at the scenario's end: stop the others (the recorder closes its bag on SIGINT)
    actions.append(RegisterEventHandler(OnProcessExit(
        target_action=sim, on_exit=[EmitEvent(event=Shutdown(reason="scenario finished"))])))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="e2_obstacle.yaml",
                              description="scenario YAML: a name in config/ or a path"),
        DeclareLaunchArgument("method", default_value="",
                              description="constraint_smoother method; empty = config/smoother.yaml's"),
        DeclareLaunchArgument("bag", default_value="",
                              description="record to this rosbag2 folder; empty = no recorder"),
        DeclareLaunchArgument("duration", default_value="",
                              description="run length [sim s]; empty = the scenario's"),
        DeclareLaunchArgument("mode", default_value="lockstep",
                              description="lockstep (deterministic) or realtime (free-running)"),
        OpaqueFunction(function=_nodes),
    ])
