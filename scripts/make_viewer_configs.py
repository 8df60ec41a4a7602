"""Write config/foxglove_layout.json, the Foxglove layout for a bag of this package (or the live
topics through foxglove_bridge), with Foxglove's own layout builder (foxglove-sdk,
``foxglove.layouts``; requirements/test.txt, test/test_viewer_configs.py checks the committed file
is what this writes):

- a 3D panel in ``world``: the robot (/robot_markers, the sim's link shapes) and the real and
  smoothed obstacles (/constraints/markers);
- |tau_dot| per joint: the derivative of each commanded torque (Foxglove's ``@derivative``
  modifier of a message path) against the header-less command's receive time;
- the real vs the smoothed obstacle centre (x, y, z of the first obstacle), by header stamp.

    python scripts/make_viewer_configs.py          # rewrites config/foxglove_layout.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from foxglove import layouts as fl

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from smooth_constraint_control.contract import topics  # noqa: E402 - after the path

OUT = REPO / "config" / "foxglove_layout.json"
JOINTS = 7
JOINT_COLOURS = ["#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf"]


def scene() -> fl.ThreeDeePanel:
    markers = fl.BaseRendererRosMarkerTopicSettings(visible=True)
    return fl.ThreeDeePanel(title="robot and obstacles (world)", config=fl.ThreeDeeConfig(
        follow_tf="world", fixed_frame="world", follow_mode="follow-none",
        topics={topics.ROBOT_MARKERS: markers, topics.MARKERS: markers},
        camera_state=fl.ThreeDeeCameraState(distance=2.2, perspective=True, phi=65.0,
                                            theta_offset=90.0, target=(0.3, 0.0, 0.4),
                                            fovy=45.0, near=0.01, far=100.0)))


def torque_rates() -> fl.PlotPanel:
    series = [fl.PlotSeries(value=f"{topics.EFFORT_COMMANDS}.data[{j}].@derivative",
                            label=f"joint {j + 1}", color=JOINT_COLOURS[j], enabled=True,
                            timestamp_method="receiveTime") for j in range(JOINTS)]
    return fl.PlotPanel(title="tau_dot per joint [N m/s]", config=fl.PlotConfig(
        paths=series, show_legend=True, legend_display="top", y_axis_label="N m/s"))


def obstacle() -> fl.PlotPanel:
    series = []
    for topic, name, style in ((topics.OBSTACLE_PREVIEW, "real", "solid"),
                               (topics.SMOOTHED_OBSTACLES, "smoothed", "dashed")):
        for axis, colour in zip("xyz", ("#d62728", "#2ca02c", "#1f77b4")):
            series.append(fl.PlotSeries(
                value=f"{topic}.points[0].transforms[0].translation.{axis}",
                label=f"{name} {axis}", color=colour, line_style=style, enabled=True,
                timestamp_method="headerStamp"))
    return fl.PlotPanel(title="real vs smoothed obstacle centre [m]", config=fl.PlotConfig(
        paths=series, show_legend=True, legend_display="top", y_axis_label="m"))


def layout() -> fl.Layout:
    plots = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=1, content=torque_rates()),
        fl.SplitItem(proportion=1, content=obstacle())])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=1.4, content=scene()), fl.SplitItem(proportion=1, content=plots)]))


def text() -> str:
    return json.dumps(json.loads(layout().to_json()), indent=2) + "\n"


if __name__ == "__main__":
    OUT.write_text(text())
    print(f"written: {OUT}")
