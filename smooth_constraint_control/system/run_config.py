"""The parameters each node runs with, for one scenario: the same for the run over ROS and the run
in one process, so both compute the same numbers.

For a node, in order: its ``config/<node>.yaml`` (which equals its built-in defaults, see
``test/test_config_defaults.py``), the scenario's section (``controller:`` / ``smoother:``), the
run's mode (``lockstep``: wall-clock timeouts raised so that CPU load cannot change the result;
or ``realtime``: the sim free-running at its real-time factor, the smoother on its sim-time
timer, the controller answering at once), the duration override, the
smoother ``method`` if given, then ``--set SECTION.NAME=VALUE`` overrides. Every overridden name
must be a parameter of the node: a misspelt override is an error, not silently ignored.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Sequence

import yaml

from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.paths import config_path
from smooth_constraint_control.contract.scenario import Scenario, to_ns
from smooth_constraint_control.contract.scenario_file import load_scenario
from smooth_constraint_control.models.robot_model import load_robot_model

MODES = ("lockstep", "realtime")
LOCKSTEP_COMMAND_TIMEOUT = 10.0   # [wall s] sim_bridge command_timeout in a lockstep run
LOCKSTEP_BOUNDS_TIMEOUT = 5.0     # [wall s] whole_body_controller lockstep_timeout in a lockstep run

NODE_CONFIG = {"whole_body_controller": "controller.yaml", "constraint_smoother": "smoother.yaml",
               "sim_bridge": "sim_bridge.yaml"}
SECTION_NODE = {"controller": "whole_body_controller", "smoother": "constraint_smoother",
                "sim": "sim_bridge"}


def default_parameters(node: str) -> dict[str, Any]:
    """The node's parameters as in its config/*.yaml."""
    path = config_path(NODE_CONFIG[node])
    doc = yaml.safe_load(path.read_text())
    try:
        return dict(doc["/**"]["ros__parameters"])
    except (TypeError, KeyError):
        raise ConfigError(f"{path}: expected '/**: ros__parameters:' mapping") from None


def parse_sets(items: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``["smoother.alpha=1e5", ...]`` -> {"smoother": {"alpha": 100000.0}} (YAML-typed values)."""
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        section, dot, name = key.partition(".")
        if not sep or not dot or section not in SECTION_NODE or not name:
            raise ConfigError(f"--set {item!r}: expected SECTION.NAME=VALUE with SECTION in "
                              f"{sorted(SECTION_NODE)}")
        out.setdefault(section, {})[name] = yaml.safe_load(raw)
    return out


def _typed_like(default, value, where: str):
    """Coerce ints written for float parameters (YAML ``1e5`` is a str in PyYAML, ``2`` an int)."""
    if isinstance(default, float) and not isinstance(value, bool):
        if isinstance(value, (int, float)):
            return float(value)
        if isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                raise ConfigError(f"{where}: {value!r} is not a number") from None
    if isinstance(default, list) and default and isinstance(default[0], float) and isinstance(value, list):
        return [float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v for v in value]
    return value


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
    scenario = scenario_file if isinstance(scenario_file, Scenario) else load_scenario(scenario_file, load_robot_model())
    duration = check_duration(duration, scenario)
    return scenario if duration is None else dataclasses.replace(scenario, duration=duration)


def _mode_sections(mode: str) -> dict[str, dict[str, Any]]:
    if mode not in MODES:
        raise ConfigError(f"mode {mode!r}: use one of {MODES}")
    if mode == "lockstep":
        # wall-clock timeouts long enough that a loaded machine never fires them: a fired one
        # (the sim's hold, the controller answering without the MPC step's bounds) would make the
        # run depend on CPU speed; a node that dies still ends the run (the launcher sees it)
        return {"sim_bridge": {"mode": "lockstep", "command_timeout": LOCKSTEP_COMMAND_TIMEOUT},
                "constraint_smoother": {},
                "whole_body_controller": {"lockstep_timeout": LOCKSTEP_BOUNDS_TIMEOUT}}
    return {"sim_bridge": {"mode": "realtime"}, "constraint_smoother": {"free_running": True},
            "whole_body_controller": {"lockstep": False}}


def node_overrides(scenario: Scenario, sets: dict[str, dict[str, Any]] | None = None,
                   method: str | None = None, *, duration: float | None = None,
                   mode: str = "lockstep") -> dict[str, dict[str, Any]]:
    """{node: overrides} on top of the config files (what the ROS run writes to a params file)."""
    by_mode = _mode_sections(mode)
    sim = {"scenario_file": str(scenario.path), **by_mode["sim_bridge"]}
    duration = check_duration(duration, scenario)
    if duration is not None:
        sim["duration"] = duration
    sections = {
        "whole_body_controller": ({**scenario.controller, **by_mode["whole_body_controller"]},
                                  f"{scenario.path}: controller"),
        "constraint_smoother": ({**scenario.smoother, **by_mode["constraint_smoother"]},
                                f"{scenario.path}: smoother"),
        "sim_bridge": (sim, "run"),
    }
    if method is not None:
        sections["constraint_smoother"][0]["method"] = method
    for section, values in (sets or {}).items():
        sections[SECTION_NODE[section]][0].update(values)
    out = {}
    for node, (values, where) in sections.items():
        defaults = default_parameters(node)
        unknown = sorted(set(values) - set(defaults))
        if unknown:
            raise ConfigError(f"{where}: {node} has no parameter(s) {unknown}")
        out[node] = {k: _typed_like(defaults[k], v, f"{where}.{k}") for k, v in values.items()}
    return out


def node_parameters(scenario: Scenario, sets: dict[str, dict[str, Any]] | None = None,
                    method: str | None = None, *, duration: float | None = None,
                    mode: str = "lockstep") -> dict[str, dict[str, Any]]:
    """{node: full parameter mapping} = config file + overrides (what the in-process run uses)."""
    over = node_overrides(scenario, sets, method, duration=duration, mode=mode)
    return {node: {**default_parameters(node), **over[node]} for node in NODE_CONFIG}
