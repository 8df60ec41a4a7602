"""Node parameters, declared once: in the core config of each node (a frozen dataclass).

Every field of a node's config is made with :func:`parameter`, which holds what a ROS parameter
needs and nothing is written twice:

- its default (the ROS value: its type is the parameter's type), description, range or choices;
- ``live``: whether it may change on a running node (the others are declared read-only);
- ``scenario``: the scenario value it is bound to (``contract.scenario.SCENARIO_KEYS``: the
  timing, the obstacles, the force bounds). Those are written once, in the scenario; a node takes
  them from its scenario file and refuses to start when it is given a value that disagrees;
- ``none``: a list that may be empty. ROS parameters cannot be empty lists, so the empty list is
  declared as the one-element list of its type's zero (``[""]``, ``[0.0]``) and read back as empty.

From the fields derive the node's ROS parameter table and descriptors (``node_support``), the
generated ``config/*.yaml`` and ``docs/parameters.md`` (``system.param_docs``) and the check of the
launcher's overrides (``system.run_config``). A config is made from a parameter mapping by
:meth:`NodeConfig.from_parameters`: an unknown name raises, every value is checked against its
field (type, finite, range, choices), then the config's own :meth:`NodeConfig.check` runs the
checks across fields. A live change goes the same way on the whole new mapping, so a running
node accepts exactly what it would accept at start-up. Errors are :class:`ConfigError` and name
the parameter and the value.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

from .errors import ConfigError
from .scenario import SCENARIO_KEYS, ScenarioHeader

_ZERO = {str: "", float: 0.0, int: 0, bool: False}


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter of a node (see the module docstring)."""

    name: str
    default: Any
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] | None = None
    live: bool = False
    scenario: str | None = None
    none: bool = False

    @property
    def element(self) -> type | None:
        """The element type of a list parameter (None for a scalar)."""
        if not isinstance(self.default, (list, tuple)):
            return None
        return type(self.default[0])

    @property
    def kind(self) -> type:
        return list if self.element is not None else type(self.default)

    def encode(self, value) -> Any:
        """The ROS parameter value of a config value (tuples as lists; () as the placeholder)."""
        if self.element is None:
            return value
        value = list(value)
        return value if value else [_ZERO[self.element]]

    def check(self, value, where: str = "") -> Any:
        """``value`` as the config holds it (floats for ints given to a float, lists as tuples,
        the placeholder of a ``none`` list as ()); ConfigError naming the parameter otherwise."""
        def fail(why):
            return ConfigError(f"{where}{self.name} = {value!r}: {why}")

        if self.element is None:
            v = self._scalar(value, self.kind, fail)
            self._in_range(v, fail)
            return v
        if not isinstance(value, (list, tuple)):
            raise fail(f"expected a list of {self.element.__name__}")
        items = tuple(self._scalar(x, self.element, fail) for x in value)
        if self.none and items == (_ZERO[self.element],):
            return ()
        for x in items:
            self._in_range(x, fail)
        return items

    @staticmethod
    def _scalar(value, kind: type, fail):
        if kind is bool:
            if not isinstance(value, bool):
                raise fail("expected true or false")
            return value
        if kind is int:
            if isinstance(value, float) and value.is_integer():
                return int(value)           # 1.0 for an integer parameter: the integer it is
            if isinstance(value, bool) or not isinstance(value, int):
                raise fail("expected an integer")
            return value
        if kind is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise fail("expected a number")
            if not math.isfinite(value):
                raise fail("not finite")
            return float(value)
        if not isinstance(value, str):
            raise fail("expected a string")
        return value

    def _in_range(self, v, fail) -> None:
        if self.choices is not None and v not in self.choices:
            raise fail(f"one of {', '.join(self.choices)}")
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            if self.min is not None and v < self.min:
                raise fail(f"below its minimum {self.min:g}")
            if self.max is not None and v > self.max:
                raise fail(f"above its maximum {self.max:g}")

    def range_text(self) -> str:
        """"[min, max]", "one of a, b" or "" (for the docs)."""
        if self.choices is not None:
            return "one of " + ", ".join(f"`{c}`" for c in self.choices)
        if self.min is None and self.max is None:
            return ""
        lo = "" if self.min is None else f"{self.min:g}"
        hi = "" if self.max is None else f"{self.max:g}"
        return f"[{lo}, {hi}]"


def parameter(default, description: str, *, min: float | None = None, max: float | None = None,
              choices=None, live: bool = False, scenario: str | None = None,
              none: bool = False) -> Any:
    """A dataclass field that is a node parameter (see the module docstring)."""
    if isinstance(default, (list, tuple)) and not default:
        raise ValueError("a ROS parameter cannot default to an empty list: use none=True and "
                         "the placeholder")
    if scenario is not None and scenario not in SCENARIO_KEYS:
        raise ValueError(f"scenario={scenario!r}: not one of {SCENARIO_KEYS}")
    meta = {"description": description, "min": min, "max": max, "live": live,
            "choices": tuple(choices) if choices is not None else None, "scenario": scenario,
            "none": none}
    if isinstance(default, (list, tuple)):
        value = tuple(default)
        return dataclasses.field(default=value, metadata={"parameter": (list(default), meta)})
    return dataclasses.field(default=default, metadata={"parameter": (default, meta)})


class NodeConfig:
    """Base of the core configs: build from parameters, check, encode (a frozen dataclass)."""

    def __post_init__(self) -> None:
        for spec in self.specs():
            object.__setattr__(self, spec.name, spec.check(getattr(self, spec.name)))
        self.check()

    def check(self) -> None:
        """The checks across fields (ConfigError); none by default."""

    @classmethod
    def specs(cls) -> tuple[ParamSpec, ...]:
        out = []
        for f in dataclasses.fields(cls):
            if "parameter" in f.metadata:
                default, meta = f.metadata["parameter"]
                out.append(ParamSpec(f.name, default, **meta))
        return tuple(out)

    @classmethod
    def spec(cls, name: str) -> ParamSpec:
        for s in cls.specs():
            if s.name == name:
                return s
        raise KeyError(name)

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any], where: str = ""):
        """The config of a parameter mapping (missing names take their defaults)."""
        known = {s.name for s in cls.specs()}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ConfigError(f"{where}unknown parameter(s) {unknown} (known: {sorted(known)})")
        return cls(**dict(values))

    def parameters(self) -> dict[str, Any]:
        """{name: ROS value} of every parameter."""
        return {s.name: s.encode(getattr(self, s.name)) for s in self.specs()}

    def changed(self, other: "NodeConfig") -> list[str]:
        """The parameters whose value differs in ``other``."""
        return [s.name for s in self.specs() if getattr(self, s.name) != getattr(other, s.name)]

    def replace(self, **changes):
        return dataclasses.replace(self, **changes)

    def check_scenario(self, header: ScenarioHeader, node: str = "") -> None:
        """ConfigError (one line) if a scenario-bound parameter disagrees with the scenario."""
        for s in self.specs():
            if s.scenario is None:
                continue
            want = s.check(header.value(s.scenario))
            if getattr(self, s.name) != want:
                raise ConfigError(
                    f"{node + ': ' if node else ''}{s.name} = {s.encode(getattr(self, s.name))} "
                    f"disagrees with the scenario {header.path.name} ({s.scenario}: "
                    f"{s.encode(want)}); it is the scenario's value: leave it unset or change the "
                    f"scenario")


def scenario_values(cls: type[NodeConfig], header: ScenarioHeader) -> dict[str, Any]:
    """{name: ROS value} of the node's scenario-bound parameters, from the scenario."""
    return {s.name: s.encode(s.check(header.value(s.scenario))) for s in cls.specs()
            if s.scenario is not None}
