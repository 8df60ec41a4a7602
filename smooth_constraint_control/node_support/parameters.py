"""A node's core config as its ROS parameters (the ROS side of ``contract.parameters``).

:class:`ConfigParameters` declares every field of a node's config with its descriptor (the
description, the range, the choices, read-only unless ``live``), takes the scenario-bound ones
from the node's scenario file, and refuses a start-up value that disagrees with the scenario;
without a scenario file (``scenario_file`` empty, the default) they are the node's own. A
later ``ros2 param set`` goes the start-up way: the whole new mapping is checked as a config,
then handed to the node's ``apply``; success is reported only once it is applied.
"""

from __future__ import annotations

import sys
from typing import Any, Callable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node

from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.parameters import NodeConfig, ParamSpec
from smooth_constraint_control.contract.scenario_file import read_scenario_header


#: the parameters rclpy declares on every node
ROS_PARAMETERS = ("use_sim_time", "start_type_description_service")


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ROS descriptor of one parameter: description, range, choices, read-only."""
    d = ParameterDescriptor(description=spec.description, read_only=not spec.live)
    if spec.choices is not None:
        d.additional_constraints = "one of: " + ", ".join(spec.choices)
    if spec.element is None and (spec.min is not None or spec.max is not None):
        lo = spec.min if spec.min is not None else -sys.float_info.max
        hi = spec.max if spec.max is not None else sys.float_info.max
        if spec.kind is int:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(min(hi, 2**63 - 1)),
                                            step=1)]
        elif spec.kind is float:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi))]
    if spec.scenario is not None:
        d.additional_constraints = f"the scenario's {spec.scenario} (scenario_file)"
    return d


class ConfigParameters:
    """The node's config, declared as its parameters and kept in step with them."""

    def __init__(self, node: Node, cls: type[NodeConfig],
                 apply: Callable[[NodeConfig], None] | None = None):
        self._node, self._cls, self._apply = node, cls, apply
        specs = cls.specs()
        bound = [s for s in specs if s.scenario is not None]
        values: dict[str, Any] = {}
        header = None
        if bound:   # the scenario first: the bound parameters default to its values (none: their own)
            values["scenario_file"] = self._declare(cls.spec("scenario_file"), None)
            if values["scenario_file"]:
                header = read_scenario_header(values["scenario_file"])
        for s in specs:
            if s.name not in values:
                default = s.encode(s.check(header.value(s.scenario))) \
                    if s.scenario and header is not None else None
                values[s.name] = self._declare(s, default)
        self.config = cls.from_parameters(values)
        if header is not None:
            self.config.check_scenario(header, node.get_name())
        unknown = sorted(n for n in getattr(node, "_parameter_overrides", {})
                         if n not in values and n not in ROS_PARAMETERS
                         and not n.startswith("qos_overrides."))
        if unknown:   # a misspelt or misplaced parameter must not be dropped silently
            raise ConfigError(f"unknown parameter(s) {unknown}: not parameters of {node.get_name()} "
                              f"(docs/parameters.md)")
        self.values = values
        node.add_on_set_parameters_callback(self._on_set)

    def _declare(self, spec: ParamSpec, default) -> Any:
        value = spec.default if default is None else default
        return self._node.declare_parameter(spec.name, value, descriptor(spec)).value

    def _on_set(self, params) -> SetParametersResult:
        new = dict(self.values)
        for p in params:
            if p.name in new:
                new[p.name] = p.value
        if new == self.values:   # e.g. use_sim_time: not ours
            return SetParametersResult(successful=True)
        try:
            config = self._cls.from_parameters(new)
            if self._apply is not None:
                self._apply(config)
        except (ConfigError, ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.values, self.config = new, config
        return SetParametersResult(successful=True)
