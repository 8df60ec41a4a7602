"""Write config/foxglove_layout.json, the Foxglove layout for a bag of this package (or the live
topics through foxglove_bridge), in the format of the app's *Export layout* / *Import layout*
(panels by id in ``configById``, their arrangement in ``layout``); test/test_viewer_configs.py
checks the committed file is what this writes and that every panel of the arrangement is
configured:

- a 3D panel in ``world``: the robot (/robot_markers, the sim's link shapes) and the real and
  smoothed obstacles (/constraints/markers), with a grid;
- tau_dot per joint: the derivative of each commanded torque (the ``@derivative`` modifier of
  Foxglove's message paths) by receive time (the command has no header stamp), for the 7 joints
  of the LWR and the Panda (another arm: add or remove series in the app);
- the real vs the smoothed obstacle centre (x, y, z of the first obstacle) by header stamp.

    python scripts/make_viewer_configs.py          # rewrites config/foxglove_layout.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from matplotlib.colors import to_hex

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from smooth_constraint_control.contract import topics  # noqa: E402 - after the path
from smooth_constraint_control.study.plotting import JOINT_COLOURS  # noqa: E402 - the figures'

OUT = REPO / "config" / "foxglove_layout.json"
JOINTS = 7
SCENE, RATES, OBSTACLE = "3D!robot", "Plot!tau_dot", "Plot!obstacle"


def scene() -> dict:
    return {
        "foxglovePanelTitle": "robot and obstacles (world)",
        "cameraState": {"distance": 2.2, "perspective": True, "phi": 65.0, "thetaOffset": 90.0,
                        "target": [0.3, 0.0, 0.4], "targetOffset": [0, 0, 0],
                        "targetOrientation": [0, 0, 0, 1], "fovy": 45.0, "near": 0.01,
                        "far": 100.0},
        "followMode": "follow-none", "followTf": "world", "scene": {}, "transforms": {},
        "topics": {topics.ROBOT_MARKERS: {"visible": True}, topics.MARKERS: {"visible": True}},
        "layers": {"grid": {"layerId": "foxglove.Grid", "instanceId": "grid", "visible": True,
                            "frameId": "world", "size": 2, "divisions": 20, "lineWidth": 1,
                            "color": "#a0a0a4", "position": [0, 0, 0], "rotation": [0, 0, 0]}},
        "imageMode": {},
    }


def plot(title: str, series: list[dict]) -> dict:
    return {"foxglovePanelTitle": title, "paths": series, "showLegend": True,
            "legendDisplay": "top", "showXAxisLabels": True, "showYAxisLabels": True,
            "showPlotValuesInLegend": False, "isSynced": True, "xAxisVal": "timestamp"}


def torque_rates() -> dict:
    return plot("tau_dot per joint [N m/s]", [
        {"value": f"{topics.EFFORT_COMMANDS}.data[{j}].@derivative", "label": f"joint {j + 1}",
         "color": to_hex(JOINT_COLOURS[j % len(JOINT_COLOURS)]), "enabled": True,
         "timestampMethod": "receiveTime"} for j in range(JOINTS)])


def obstacle() -> dict:
    series = []
    for topic, name, size in ((topics.OBSTACLE_PREVIEW, "real", 2.0),
                              (topics.SMOOTHED_OBSTACLES, "smoothed", 1.0)):
        for axis, colour in zip("xyz", ("#d62728", "#2ca02c", "#1f77b4")):
            series.append({"value": f"{topic}.points[0].transforms[0].translation.{axis}",
                           "label": f"{name} {axis}", "color": colour, "lineSize": size,
                           "enabled": True, "timestampMethod": "headerStamp"})
    return plot("real vs smoothed obstacle centre [m]", series)


def layout() -> dict:
    return {
        "configById": {SCENE: scene(), RATES: torque_rates(), OBSTACLE: obstacle()},
        "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1.0},
        "layout": {"direction": "row", "splitPercentage": 58, "first": SCENE,
                   "second": {"direction": "column", "first": RATES, "second": OBSTACLE}},
    }


def text() -> str:
    return json.dumps(layout(), indent=2, ensure_ascii=False) + "\n"


if __name__ == "__main__":
    OUT.write_text(text())
    print(f"written: {OUT}")
