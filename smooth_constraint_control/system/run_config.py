"""The parameters each node runs with, for one scenario: the same for the run over ROS and the run
in one process, so both compute the same numbers.

For a node, in order: its core config's defaults (which ``config/<node>.yaml`` holds, generated
from them), the scenario's file and its bound values (timing, obstacles, force bounds: written once
in the scenario and handed to every node), the scenario's section (``controller:`` /
``smoother:``), the run's mode (``lockstep``: wall-clock timeouts raised so that CPU load cannot
change the result; or ``realtime``: the sim free-running at its real-time factor, the smoother on
its sim-time timer, the controller answering at once), the duration override, the smoother
``method`` if given, then ``--set SECTION.NAME=VALUE`` overrides. Every name must be a parameter
of the node, every value must be one its config accepts, and a scenario-bound parameter cannot be
set here (its value is the scenario's): each is a ConfigError naming what was wrong, before any
node starts.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Sequence

import yaml

from constraint_smoother.config import SmootherConfig
from sim_bridge.config import SimBridgeConfig
from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.parameters import NodeConfig, scenario_values
from smooth_constraint_control.contract.scenario import Scenario, to_ns
from smooth_constraint_control.contract.scenario_file import load_scenario, read_scenario_header
from smooth_constraint_control.models.robot_model import shared_robot_model
from whole_body_controller.config import ControllerConfig

MODES = ("lockstep", "realtime")
LOCKSTEP_COMMAND_TIMEOUT = 10.0   # [wall s] sim_bridge command_timeout in a lockstep run
LOCKSTEP_BOUNDS_TIMEOUT = 5.0     # [wall s] whole_body_controller lockstep_timeout in a lockstep run
#: [wall s] sim_bridge startup_timeout of a system run: the launcher started every peer, so one
#: that is not there after this long has failed (alone, the sim waits as long as it takes)
SYSTEM_STARTUP_TIMEOUT = 30.0
#: [sim s] constraint_smoother future_tolerance in a lockstep run: the smoother's sim time comes
#: from /clock, which rclpy's TimeSource takes best-effort with depth 1, so on a loaded machine it
#: lags the previews (measured: 20 ms, two MPC steps, at --jobs 2 on 2 cores, where the default
#: 10 ms refused the sim's own preview and stalled the run); a lockstep answer is stamped with the
#: preview's own time, so the value changes no result, and a preview stamped further ahead is
#: still refused
LOCKSTEP_PREVIEW_TOLERANCE = 0.5

NODE_CONFIG = {"whole_body_controller": "controller.yaml", "constraint_smoother": "smoother.yaml",
               "sim_bridge": "sim_bridge.yaml"}
NODE_CLASS: dict[str, type[NodeConfig]] = {"whole_body_controller": ControllerConfig,
                                           "constraint_smoother": SmootherConfig,
                                           "sim_bridge": SimBridgeConfig}
SECTION_NODE = {"controller": "whole_body_controller", "smoother": "constraint_smoother",
                "sim": "sim_bridge"}


def parse_value(raw: str, what: str) -> Any:
    """A command-line value as YAML (``1e5`` a number, ``[a, b]`` a list, ``true`` a bool)."""
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{what}: not a YAML value ({exc})") from None
    if isinstance(value, str):   # PyYAML reads 1e5 as a string: take it as the number it is
        try:
            value = float(value)
        except ValueError:
            pass
    return value


def parse_sets(items: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``["smoother.alpha=1e5", ...]`` -> {"smoother": {"alpha": 100000.0}} (YAML-typed values)."""
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        section, dot, name = key.partition(".")
        if not sep or not dot or section not in SECTION_NODE or not name:
            raise ConfigError(f"--set {item!r}: expected SECTION.NAME=VALUE with SECTION in "
                              f"{sorted(SECTION_NODE)}")
        out.setdefault(section, {})[name] = parse_value(raw, f"--set {item!r}")
    return out


def check_duration(duration: float | None, scenario: Scenario) -> float | None:
    """A run-length override [s]: finite, > 0 and a whole number of control steps (or None)."""
    if duration is None:
        return None
    if isinstance(duration, bool) or not isinstance(duration, (int, float)) \
            or not math.isfinite(duration) or duration <= 0:
        raise ConfigError(f"duration {duration!r}: must be a finite number of seconds > 0")
    if to_ns(duration) % scenario.dt_ns:
        raise ConfigError(f"duration {duration} s: not a whole number of control steps "
                          f"dt = {scenario.dt} s")
    return float(duration)


def scenario_for_run(scenario_file: str | Path | Scenario, duration: float | None = None) -> Scenario:
    """The scenario a run uses: the file's, with ``duration`` replaced if given (shorter or
    longer; schedules hold their last value). The sim node does the same with its ``duration``."""
    if isinstance(scenario_file, Scenario):
        scenario = scenario_file
    else:
        header = read_scenario_header(scenario_file)
        scenario = load_scenario(scenario_file, shared_robot_model(header.robot, str(header.path)))
    duration = check_duration(duration, scenario)
    return scenario if duration is None else dataclasses.replace(scenario, duration=duration)


def _mode_sections(mode: str) -> dict[str, dict[str, Any]]:
    if mode not in MODES:
        raise ConfigError(f"mode {mode!r}: use one of {MODES}")
    if mode == "lockstep":
        # wall-clock timeouts long enough that a loaded machine never fires them: a fired one
        # (the sim's hold, the controller answering without the MPC step's bounds) would make the
        # run depend on CPU speed; a node that dies still ends the run (the launcher sees it)
        return {"sim_bridge": {"mode": "lockstep", "command_timeout": LOCKSTEP_COMMAND_TIMEOUT,
                               "startup_timeout": SYSTEM_STARTUP_TIMEOUT},
                "constraint_smoother": {"future_tolerance": LOCKSTEP_PREVIEW_TOLERANCE},
                "whole_body_controller": {"lockstep_timeout": LOCKSTEP_BOUNDS_TIMEOUT}}
    return {"sim_bridge": {"mode": "realtime", "startup_timeout": SYSTEM_STARTUP_TIMEOUT},
            "constraint_smoother": {"free_running": True},
            "whole_body_controller": {"lockstep": False}}


def _checked(node: str, values: dict[str, Any], where: str) -> dict[str, Any]:
    """``values`` as the node's ROS parameters: every name known and not the scenario's, every
    value one its config field accepts (ints for floats become floats, tuples lists)."""
    cls = NODE_CLASS[node]
    known = {s.name: s for s in cls.specs()}
    out = {}
    for name, value in values.items():
        spec = known.get(name)
        if spec is None:
            raise ConfigError(f"{where}: {node} has no parameter {name!r} (known: {sorted(known)})")
        if spec.scenario is not None:
            raise ConfigError(f"{where}.{name}: the scenario's {spec.scenario}, written once in "
                              f"the scenario file: not a {node} setting")
        out[name] = spec.encode(spec.check(value, f"{where}: "))
    return out


def node_overrides(scenario: Scenario, sets: dict[str, dict[str, Any]] | None = None,
                   method: str | None = None, *, duration: float | None = None,
                   mode: str = "lockstep") -> dict[str, dict[str, Any]]:
    """{node: overrides} on top of the defaults (what the ROS run writes to a params file)."""
    by_mode = _mode_sections(mode)
    duration = check_duration(duration, scenario)
    sections = {
        "whole_body_controller": ({**scenario.controller, **by_mode["whole_body_controller"]},
                                  f"{scenario.path}: controller"),
        "constraint_smoother": ({**scenario.smoother, **by_mode["constraint_smoother"],
                                 **({"method": method} if method is not None else {})},
                                f"{scenario.path}: smoother"),
        "sim_bridge": ({**by_mode["sim_bridge"], **({"duration": duration} if duration else {})},
                       "run"),
    }
    for section, values in (sets or {}).items():
        node = SECTION_NODE.get(section)
        if node is None:
            raise ConfigError(f"sets: unknown section {section!r}; the sections are "
                              f"{sorted(SECTION_NODE)}")
        sections[node] = ({**sections[node][0], **values}, f"--set {section}")
    out = {}
    for node, (values, where) in sections.items():
        cls = NODE_CLASS[node]
        checked = _checked(node, values, where)
        bound = scenario_values(cls, scenario.header)
        out[node] = {"scenario_file": str(scenario.path), **bound, **checked}
        config = cls.from_parameters(out[node], f"{where}: ")   # the checks across fields too
        config.check_scenario(scenario.header, node)
        if node == "whole_body_controller":                   # and those on the robot
            try:
                config.check_robot(shared_robot_model(scenario.robot, str(scenario.path)))
            except ConfigError as exc:
                raise ConfigError(f"{where}: {exc}") from None
    return out



def node_parameters(scenario: Scenario, sets: dict[str, dict[str, Any]] | None = None,
                    method: str | None = None, *, duration: float | None = None,
                    mode: str = "lockstep") -> dict[str, dict[str, Any]]:
    """{node: full parameter mapping} = defaults + overrides (what the in-process run uses)."""
    over = node_overrides(scenario, sets, method, duration=duration, mode=mode)
    return {node: {**cls().parameters(), **over[node]} for node, cls in NODE_CLASS.items()}


def node_configs(scenario: Scenario, sets: dict[str, dict[str, Any]] | None = None,
                 method: str | None = None, *, duration: float | None = None,
                 mode: str = "lockstep") -> dict[str, NodeConfig]:
    """{node: its core config} for a run, as each node builds it from its parameters."""
    params = node_parameters(scenario, sets, method, duration=duration, mode=mode)
    return {node: NODE_CLASS[node].from_parameters(params[node]) for node in NODE_CLASS}
