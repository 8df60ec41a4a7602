"""The α/β × N_T map (study.sweep): N_T reaches the smoother and the previews, the points run the
main job's code path and metrics on the study's engine (a Dask local cluster), the document and
figure are written, --resume keeps points."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from smooth_constraint_control.study import rows, sweep
from smooth_constraint_control.system.closed_loop import build_cores
from smooth_constraint_control.system.run_config import node_configs, scenario_for_run


def test_the_map_is_the_issue_s():
    pts = sweep.points()
    assert pts[0]["method"] == "none"
    assert len(pts) == 1 + 2 * 7 * 5
    assert {p["ratio"] for p in pts[1:]} == {1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7}
    assert {p["horizon"] for p in pts[1:]} == {0.5, 1.0, 1.5, 2.0, 3.0}
    assert len({sweep.point_name(p) for p in pts}) == len(pts)


@pytest.mark.parametrize("horizon", [0.5, 3.0])
def test_a_replaced_horizon_reaches_the_smoother_and_the_previews(horizon):
    base = scenario_for_run(rows.TABLE_I.scenario)
    sc = dataclasses.replace(base, preview_horizon=horizon)
    cfg = node_configs(sc, {"smoother": {"alpha": 1e3, "beta": 1.0}}, "mpc_dynamic")
    assert cfg["constraint_smoother"].preview_horizon == horizon
    assert cfg["constraint_smoother"].horizon_steps == round(horizon / 0.01)
    world, smoother, _ = build_cores(sc, cfg)
    # the jump at 3.8 s is in the preview from 3.8 - N_T on, not before
    seen = world.player.obstacle_preview(round((3.8 - horizon) / sc.dt))
    before = world.player.obstacle_preview(round((3.8 - horizon - 0.01) / sc.dt))
    assert seen.times[-1] == pytest.approx(horizon) and len(seen.times) == 2
    assert len(before.times) == 1
    assert smoother.cfg.preview_horizon == horizon


def test_points_run_and_resume(tmp_path, monkeypatch):
    sel = [{"method": "none", "ratio": None, "horizon": None},
           {"method": "mpc_dynamic", "ratio": 1e3, "horizon": 0.5}]
    doc = sweep.sweep(tmp_path, jobs=1, duration=1.3, selection=sel, progress=False)
    assert [p["method"] for p in doc["points"]] == ["none", "mpc_dynamic"]
    raw, smooth = doc["points"]
    assert smooth["smoother_horizon"] == 0.5 and raw["smoother_horizon"] == 1.5
    for p in doc["points"]:
        assert p["max_abs_tau_dot"] > 0 and p["qp_failures"] == 0
        assert np.isfinite(p["min_obstacle_distance"])
    assert raw["obstacle_gap_max"] == 0.0            # method none: the raw bound itself
    assert json.loads((tmp_path / "sweep.json").read_text())["points"][1] == smooth
    sweep.fig_sweep(doc, tmp_path / "fig_sweep.png")
    assert (tmp_path / "fig_sweep.png").stat().st_size > 10_000

    def boom(*_a, **_k):
        raise AssertionError("a kept point was run again")
    monkeypatch.setattr(sweep, "run_point", boom)
    again = sweep.sweep(tmp_path, jobs=1, duration=1.3, selection=sel, progress=False, resume=True)
    assert again["points"] == doc["points"]
