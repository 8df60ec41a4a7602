"""The viewer configurations under config/: the Foxglove layout is what
scripts/make_viewer_configs.py writes, in the app's export format (every panel of the
arrangement configured, of a known kind), and both it and the RViz config name only contract
topics, the robot's and the obstacles' markers among them, in frame world. That a recorded bag
has every topic they name: test_main_job.py."""

from __future__ import annotations

import importlib.util
import json

import yaml

from conftest import REPO
from smooth_constraint_control.contract import topics as contract

LAYOUT = REPO / "config" / "foxglove_layout.json"
RVIZ = REPO / "config" / "bag_view.rviz"


def layout_topics(doc) -> set[str]:
    """Every topic a Foxglove layout reads: its 3D panels' topics and its series' paths."""
    found = set()

    def walk(node):
        if isinstance(node, dict):
            for key, value in node.items():
                if key == "topics" and isinstance(value, dict):
                    found.update(value)
                elif key == "value" and isinstance(value, str) and value.startswith("/"):
                    found.add(value.split(".", 1)[0])
                else:
                    walk(value)
        elif isinstance(node, list):
            for item in node:
                walk(item)

    walk(doc)
    return found


def rviz_topics(doc) -> set[str]:
    return {d["Topic"]["Value"] for d in doc["Visualization Manager"]["Displays"] if "Topic" in d}


def _panels(node) -> list[str]:
    """The panel ids of a layout arrangement (a split's first/second, or an id)."""
    if isinstance(node, str):
        return [node]
    return _panels(node["first"]) + _panels(node["second"])


def test_the_foxglove_layout_is_what_the_script_writes_and_every_panel_is_configured():
    spec = importlib.util.spec_from_file_location("make_viewer_configs",
                                                  REPO / "scripts" / "make_viewer_configs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert LAYOUT.read_text() == module.text(), "run scripts/make_viewer_configs.py"
    doc = json.loads(LAYOUT.read_text())
    panels = _panels(doc["layout"])
    assert sorted(panels) == sorted(doc["configById"]) and len(set(panels)) == len(panels)
    assert {p.split("!")[0] for p in panels} <= {"3D", "Plot"}
    for pid in panels:
        if pid.startswith("Plot!"):
            paths = doc["configById"][pid]["paths"]
            assert paths and all(p["enabled"] and p["timestampMethod"] in ("receiveTime",
                                                                           "headerStamp")
                                 for p in paths)


def test_the_viewer_configs_name_contract_topics_in_world():
    layout = json.loads(LAYOUT.read_text())
    rviz = yaml.safe_load(RVIZ.read_text())
    for found in (layout_topics(layout), rviz_topics(rviz)):
        assert {contract.ROBOT_MARKERS, contract.MARKERS} <= found
        assert found <= set(contract.RECORDED_TOPICS), found - set(contract.RECORDED_TOPICS)
    assert {contract.EFFORT_COMMANDS, contract.OBSTACLE_PREVIEW,
            contract.SMOOTHED_OBSTACLES} <= layout_topics(layout)
    assert rviz["Visualization Manager"]["Global Options"]["Fixed Frame"] == "world"
    assert layout["configById"]["3D!robot"]["followTf"] == "world"
