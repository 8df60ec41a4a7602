"""Closed loops of the controller in the MuJoCo simulation (sim_bridge's world), the smoother in
between, all in one process (closed_loop.run_in_process, the same loop as over ROS).

The checks are made on what the simulation measures, not on what the QP planned: the contact
force of MuJoCo's soft contact under a dropping bound, and the signed distance of the simulated
robot to a static sphere on its path (computed by coal on the simulated joint positions).
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from smooth_constraint_control.system.closed_loop import run_in_process
from smooth_constraint_control.contract.paths import config_path


def test_measured_contact_force_stays_below_the_smoothed_bound():
    """E1 until 6.5 s (the 50 → 12 N drop at 5 s, back to 16 N at 6 s): the force MuJoCo measures
    at tick k (the wrench over step k - 1) never exceeds f̄ at tick k - 1 by more than f̄'s own
    change over one step, and never exceeds the raw f_max by more than 0.5 N (the main job's E1 target)."""
    rec = run_in_process(config_path("e1_force.yaml"), method="mpc", duration=6.5)
    assert set(rec.controller_fallback) == {"none"}
    fn = np.abs(rec.contact_force[:, 2])   # the box's top face normal is +z
    fbar = rec.f_bar[:, 0]
    assert np.all(np.isfinite(fbar))
    w = rec.t >= 1.0
    step = np.max(np.abs(np.diff(fbar)))
    excess_bar = fn[1:][w[1:]] - fbar[:-1][w[1:]]
    assert excess_bar.max() <= step + 1e-3, excess_bar.max()
    assert np.max(fn[w] - rec.f_max[w, 0]) <= 0.5
    # the bound was active: the force followed it down to 12 N (the test can fail)
    k55 = int(np.searchsorted(rec.t, 5.5))
    assert fn[k55] == pytest.approx(12.0, abs=0.2)
    assert fn[int(np.searchsorted(rec.t, 4.5))] == pytest.approx(20.0, abs=0.2)


def test_static_sphere_on_the_path_in_mujoco(tmp_path):
    """E2's sinusoid with the sphere parked 12 cm along the path from t = 0 (no jump): the signed
    distance of the simulated robot to it stays ≥ 0, and the path would have gone through it."""
    doc = yaml.safe_load(config_path("e2_obstacle.yaml").read_text())
    doc["name"] = "e2_static_on_path"
    doc["duration"] = 2.5
    doc["schedules"]["obstacles"]["obstacle_1"] = [
        {"t": 0.0, "position": {"relative_to": "tool_tip", "offset": [0.0, 0.12, 0.0]}}]
    path = tmp_path / "e2_static.yaml"
    path.write_text(yaml.safe_dump(doc))
    rec = run_in_process(path, method="none")
    assert set(rec.controller_fallback) == {"none"}
    assert np.all(np.isfinite(rec.tau))
    assert rec.distance.min() >= 0.0, rec.distance.min()
    assert rec.distance.min() < 0.02     # the constraint was active (the test can fail)
