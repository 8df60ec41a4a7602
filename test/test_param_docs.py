"""docs/parameters.md is the output of the generator over the nodes' parameter tables, and lists
every parameter each node declares."""

from __future__ import annotations

import importlib

from conftest import REPO
from smooth_constraint_control.system.param_docs import NODES, render


def test_parameter_reference_is_up_to_date():
    committed = (REPO / "docs" / "parameters.md").read_text()
    assert committed == render(), ("docs/parameters.md is stale: regenerate it with "
                                   "`python -m smooth_constraint_control.system.param_docs > docs/parameters.md`")


def test_every_declared_parameter_is_listed():
    text = (REPO / "docs" / "parameters.md").read_text()
    for _exe, module, _config in NODES:
        for p in importlib.import_module(module).PARAMS:
            assert f"| `{p.name}` |" in text, p.name
