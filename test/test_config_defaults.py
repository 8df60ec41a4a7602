"""Each node starts with no arguments on the defaults of its config/*.yaml: the built-in defaults
of its parameter table equal the YAML's values, and the YAML holds no unknown parameter."""

from __future__ import annotations

import importlib

import pytest
import yaml

from conftest import REPO

NODES = [("whole_body_controller", "controller.yaml"), ("constraint_smoother", "smoother.yaml"),
         ("sim_bridge", "sim_bridge.yaml")]


@pytest.mark.parametrize("package, config", NODES)
def test_node_defaults_equal_config(package, config):
    params = importlib.import_module(f"{package}.node").PARAMS
    doc = yaml.safe_load((REPO / "config" / config).read_text())
    values = doc["/**"]["ros__parameters"]
    table = {p.name: p.default for p in params}
    assert set(values) == set(table), "config and parameter table list different names"
    for name, default in table.items():
        assert values[name] == default, name
        assert type(values[name]) is type(default), f"{name}: YAML type differs"
    assert all(p.description for p in params)
