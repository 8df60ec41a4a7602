"""Bring up the simulated system on a ROS 2 Jazzy install: the nodes of
``smooth_constraint_control.system.description.describe`` (the pip launcher's, the same
parameters and the same start gate), the run's Fast DDS profile (loopback only) unless one is
set; the launch ends when the scenario ends, and with exit code 1 when a node fails.

    ros2 launch smooth_constraint_control bringup.launch.py scenario:=e2_obstacle.yaml \\
        method:=mpc_dynamic bag:=/tmp/e2_run [duration:=4.3] [mode:=realtime] \\
        [set:="smoother.alpha=1e5 sim.real_time_factor=0.5"] [record_params:="compression:=zstd"] \
        [layout:=processes|composed] [view:=true]

docs/system.md describes the system; ``python -m smooth_constraint_control.system.run`` is the
same without a ROS install.
"""

import atexit
import os
import shutil
import tempfile
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler,
                            SetEnvironmentVariable, TimerAction)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "smooth_constraint_control"
CONTAINER_EXECUTABLE = "system_container"
ARGUMENTS = {   # name: (default, description)
    "scenario": ("e2_obstacle.yaml", "scenario YAML: a name in config/ or a path"),
    "method": ("", "constraint_smoother method; empty = the scenario's or config/smoother.yaml's"),
    "bag": ("", "record to this rosbag2 folder (must not exist); empty = no recorder"),
    "duration": ("", "run length [sim s]; empty = the scenario's"),
    "mode": ("lockstep", "lockstep (deterministic) or realtime (free-running at real_time_factor)"),
    "set": ("", "space-separated SECTION.NAME=VALUE overrides, SECTION in controller, smoother, "
                "sim (docs/parameters.md)"),
    "record_params": ("", "space-separated NAME:=VALUE parameters of the recorder"),
    "layout": ("processes", "the processes: processes (one per node) or composed (one "
                            "system_container, one executor)"),
    "composed": ("false", "true: the same as layout:=composed"),
    "view": ("false", "true: MuJoCo's viewer on the sim (sim.viewer; no display: a warning)"),
}


def _plain(value):
    """Numpy values and tuples as plain launch parameter values."""
    if hasattr(value, "tolist"):
        value = value.tolist()
    return list(value) if isinstance(value, tuple) else value


class NodeFailed(RuntimeError):
    """A node exited non-zero: raised in the launch, which then shuts down with exit code 1."""


def _on_exit(name, sim, files=None):
    """The handler of node process ``name``'s exit (``files``: a folder of this launch's own
    parameter files for the process, removed when it exits, not at the launch's shutdown: a
    Ctrl-C while the container still builds its nodes would take their files from under it)."""
    def handler(event, context):
        if files is not None:
            shutil.rmtree(files, ignore_errors=True)
        if event.returncode != 0:
            raise NodeFailed(f"{name} exited with {event.returncode}")
        if name == sim:      # the scenario's end: stop the others (the recorder closes its bag)
            from smooth_constraint_control.system.processes import END_SETTLE
            # after END_SETTLE, as the pip launcher: a shutdown stops every node at once, and the
            # recorder must have taken the controller's and the smoother's last samples by then
            # (without it 3 of 20 real `ros2 launch` runs had bags short of the last 1-5 messages)
            return [TimerAction(period=END_SETTLE, actions=[
                EmitEvent(event=Shutdown(reason="scenario finished"))])]
        return None
    return handler


def _system(context):
    from smooth_constraint_control.contract.errors import ConfigError
    from smooth_constraint_control.system.dds import profile_settings, unless_set
    from smooth_constraint_control.system.description import (SIM, describe, process_groups,
                                                              resolve_layout)
    from smooth_constraint_control.system.launcher import param_files
    from smooth_constraint_control.system.processes import BLOCK_STOP_SIGNALS, container_arguments
    from smooth_constraint_control.system.run_config import parse_sets

    def arg(name):
        return LaunchConfiguration(name).perform(context).strip()

    def seconds(name):
        text = arg(name)
        try:
            return float(text) if text else None
        except ValueError:
            raise ConfigError(f"{name}:={text!r}: not a number of seconds") from None

    view = ["sim.viewer=true"] if arg("view").lower() in ("true", "1", "yes") else []
    system = describe(arg("scenario"), method=arg("method") or None,
                      sets=parse_sets(arg("set").split() + view),
                      duration=seconds("duration"),
                      mode=arg("mode"), bag=os.path.abspath(arg("bag")) if arg("bag") else None,
                      recorder_params=arg("record_params").split())
    groups = process_groups(system.names, resolve_layout(
        arg("layout"), composed=arg("composed").lower() in ("true", "1", "yes")))
    share = get_package_share_directory(PACKAGE)
    # each node's process starts with SIGINT and SIGTERM held until its own handlers are in
    # (node_support.stop_signals): a Ctrl-C during its start is a clean stop, never a Python
    # start-up traceback (only the first instant of env itself, before it blocks them, is not
    # covered). A user's --launch-prefix replaces it (launch applies one prefix).
    prefix = {} if context.launch_configurations.get("launch-prefix") else {
        "prefix": " ".join(BLOCK_STOP_SIGNALS)}
    actions = [SetEnvironmentVariable(k, v) for k, v in profile_settings(os.environ).items()]
    for group in groups:
        # the process's own variables (the sim's in real time: description.REALTIME_SIM_ENV)
        env = unless_set(os.environ, system.environment(group))
        own = {"additional_env": env} if env else {}
        if group.composed:
            # the container takes parameter files (the launcher's own, written for this launch)
            folder = tempfile.mkdtemp(prefix="scc_launch_")
            # removed when the container exits (_on_exit), else when the launch process does
            atexit.register(shutil.rmtree, folder, True)
            files = param_files(system, Path(folder))
            node = Node(package=PACKAGE, executable=CONTAINER_EXECUTABLE, output="screen",
                        exec_name=CONTAINER_EXECUTABLE,
                        arguments=container_arguments({n: files[n] for n in group.nodes}),
                        **own, **prefix)
        else:
            folder = None
            spec = system.node(group.name)
            params = [os.path.join(share, "config", spec.config)] if spec.config else []
            params.append({k: _plain(v) for k, v in spec.parameters.items()})
            node = Node(package=PACKAGE, executable=spec.name, name=spec.name, output="screen",
                        exec_name=spec.name, parameters=params, **own, **prefix)
        ends = SIM in group.nodes        # the sim's process: its end is the scenario's
        actions += [node, RegisterEventHandler(OnProcessExit(
            target_action=node, on_exit=_on_exit(group.name, group.name if ends else SIM, folder)))]
    return actions


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, (default, text) in ARGUMENTS.items()] + [OpaqueFunction(function=_system)])
