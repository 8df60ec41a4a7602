"""Worker of test_video.py, run in a process whose MUJOCO_GL is set before MuJoCo is imported:
the golden E2 bag's scene (study/render.py) drawn at the instants given, once without and once
with the smoothed spheres, saved with the camera to the .npz named first."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import yaml

from smooth_constraint_control.models.robot_model import scenario_robot_model
from smooth_constraint_control.study.render import SceneRenderer
from smooth_constraint_control.study.series import from_bag
from smooth_constraint_control.system.run_config import scenario_for_run

GOLDEN = Path(__file__).resolve().parent / "golden"
WIDTH, HEIGHT = 480, 352


def main(out: str, *instants: str) -> None:
    spec = yaml.safe_load((GOLDEN / "manifest.yaml").read_text())["e2_jump"]
    scenario = scenario_for_run(spec["scenario"], spec["duration"])
    s = from_bag(GOLDEN / "e2_jump", scenario)
    scene = SceneRenderer(scenario_robot_model(scenario.robot), scenario, 0.01, WIDTH, HEIGHT)
    cam = scene.aim(s.q[::100], s.obstacles[::100])
    arrays = {"lookat": np.array(cam.lookat), "view": np.array([cam.distance, cam.azimuth,
                                                                cam.elevation, scene.fovy])}
    for i, t in enumerate(float(x) for x in instants):
        k = int(round((t - s.t[0]) / s.dt))
        scene.pose(s.q[k], s.obstacles[k])
        arrays[f"plain{i}"] = scene.render()
        arrays[f"full{i}"] = scene.render(s.obstacles_smoothed[k], s.radii_smoothed[k])
    np.savez(out, **arrays)


if __name__ == "__main__":
    main(*sys.argv[1:])
