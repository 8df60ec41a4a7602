"""The parameters each node runs with, for one scenario: the same for the run over ROS and the run
in one process, so both compute the same numbers.

For a node, in order: its ``config/<node>.yaml`` (which equals its built-in defaults, see
``test/test_config_defaults.py``), the scenario's section (``controller:`` / ``smoother:``), the
smoother ``method`` if given, then ``--set SECTION.NAME=VALUE`` overrides. Every overridden name
must be a parameter of the node: a misspelt override is an error, not silently ignored.
"""

from __future__ import annotations

from typing import Any, Sequence

import yaml

from .errors import ConfigError
from .paths import config_path
from .scenario import Scenario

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


def node_overrides(scenario: Scenario, sets: dict[str, dict[str, Any]] | None = None,
                   method: str | None = None) -> dict[str, dict[str, Any]]:
    """{node: overrides} on top of the config files (what the ROS run writes to a params file)."""
    sections = {
        "whole_body_controller": (dict(scenario.controller), f"{scenario.path}: controller"),
        "constraint_smoother": (dict(scenario.smoother), f"{scenario.path}: smoother"),
        "sim_bridge": ({"scenario_file": str(scenario.path), "mode": "lockstep"}, "run"),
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
                    method: str | None = None) -> dict[str, dict[str, Any]]:
    """{node: full parameter mapping} = config file + overrides (what the in-process run uses)."""
    over = node_overrides(scenario, sets, method)
    return {node: {**default_parameters(node), **over[node]} for node in NODE_CONFIG}
