"""Stand-ins of the few launch / launch_ros classes launch/bringup.launch.py uses, which record
what it builds (``launch`` and ``launch_ros`` are not on the registries; the real ``ros2 launch`` of
the file is checked by hand, docs/system.md "Two ways to run it"). They follow launch_ros'
signatures (``Node(package=, executable=, name=, output=, parameters=, prefix=)``,
``OnProcessExit(target_action=, on_exit=)``, ``LaunchConfiguration(name).perform(context)``,
``context.launch_configurations``)."""

from __future__ import annotations

import importlib.util
import sys
import types

from conftest import REPO

LAUNCH_FILE = REPO / "launch" / "bringup.launch.py"


class Recorded:
    """An action or event of the stand-in launch API: its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class Configuration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context.launch_configurations[self.name]


def stand_ins() -> dict[str, types.ModuleType]:
    mods = {}

    def module(name, **attrs):
        mods[name] = types.ModuleType(name)
        mods[name].__dict__.update(attrs)

    kinds = {k: type(k, (Recorded,), {}) for k in (
        "LaunchDescription", "DeclareLaunchArgument", "EmitEvent", "OpaqueFunction",
        "RegisterEventHandler", "SetEnvironmentVariable", "TimerAction", "OnProcessExit", "OnShutdown",
        "Shutdown", "Node")}
    module("launch", LaunchDescription=kinds["LaunchDescription"])
    module("launch.actions", **{k: kinds[k] for k in (
        "DeclareLaunchArgument", "EmitEvent", "OpaqueFunction", "RegisterEventHandler",
        "SetEnvironmentVariable", "TimerAction")})
    module("launch.event_handlers", OnProcessExit=kinds["OnProcessExit"], OnShutdown=kinds["OnShutdown"])
    module("launch.events", Shutdown=kinds["Shutdown"])
    module("launch.substitutions", LaunchConfiguration=Configuration)
    module("launch_ros")
    module("launch_ros.actions", Node=kinds["Node"])
    module("ament_index_python")
    module("ament_index_python.packages", get_package_share_directory=lambda pkg: str(REPO))
    return mods


def launch(monkeypatch, **arguments):
    """The entities the launch file builds with these launch arguments (defaults otherwise)."""
    for name, mod in stand_ins().items():
        monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location("bringup_launch", LAUNCH_FILE)
    launch_file = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(launch_file)
    description = launch_file.generate_launch_description()
    entities = description.args[0]
    declared = {e.args[0]: e.kwargs["default_value"] for e in entities[:-1]}
    context = types.SimpleNamespace(launch_configurations={**declared, **arguments})
    return launch_file, entities[-1].kwargs["function"](context)
