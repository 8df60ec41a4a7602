"""The study's random scenes (study/scenes.py) and its statistics (study/study_stats.py):
the drawing rule as documented, checked on the robots' own collision models; the counts and
distributions on results whose answers are known; the less-conservative count on series built
by hand."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import REPO

from smooth_constraint_control.models.robot_model import shared_robot_model
from smooth_constraint_control.study import analysis, montecarlo, report, scenes
from smooth_constraint_control.study.series import from_record
from smooth_constraint_control.system.closed_loop import run_in_process
from smooth_constraint_control.system.run_config import node_parameters, scenario_for_run
from smooth_constraint_control.study.metrics import less_conservative_steps
from smooth_constraint_control.study.study_stats import (LABELS, METHODS, from_columns, summarize,
                                                         to_columns)

SEED = 7


def test_a_scene_is_the_same_drawn_alone_or_in_a_study_and_other_seeds_differ():
    many = scenes.scenes(SEED, 6)
    assert [scenes.draw(SEED, i) for i in (5, 0, 3)] == [many[5], many[0], many[3]]
    assert scenes.draw(SEED + 1, 0) != many[0]
    assert len({s.key for s in many}) == 6


def test_every_drawn_value_is_in_its_documented_range():
    drawn = scenes.scenes(SEED, 200)
    for s in drawn:
        for name, (lo, hi) in scenes.RANGES.items():
            assert lo <= getattr(s, name) <= hi, (s, name)
        assert scenes.MIN_LANDING_GAP <= s.landing_gap <= s.safety_distance
        assert s.duration == pytest.approx(s.jump_time + s.hold + scenes.TAIL)
    share = sum(s.robot == "panda" for s in drawn) / len(drawn)
    assert abs(share - scenes.PANDA_SHARE) < 0.1
    # the reference's phase at the jump covers the documented 84°-221° (its turn at +A, then c)
    phase = [360 * s.frequency * s.jump_time for s in drawn]
    assert min(phase) < 100 and max(phase) > 190
    # the jump enters the preview after the start: announced the full N_T = 1.5 s ahead
    assert min(s.jump_time for s in drawn) > 1.5
    assert {s.side for s in drawn} == {-1, 1}


def test_table_i_is_inside_the_distribution():
    """Table I's E2 (A 0.15 m, f 0.2 Hz, d_safe 30 mm, r 50 mm, waits 0.125 m beyond its landing
    point, lands 7.9 mm from the robot) is a point of the rule's ranges."""
    table_i = {"amplitude": 0.15, "frequency": 0.2, "safety_distance": 0.03, "radius": 0.05,
               "wait_margin": 0.125}
    for name, v in table_i.items():
        lo, hi = scenes.RANGES[name]
        assert lo <= v <= hi, name
    assert scenes.MIN_LANDING_GAP <= 0.0079 <= 0.03


@pytest.mark.parametrize("robot, side", [("lwr", -1), ("lwr", 1), ("panda", -1), ("panda", 1)])
def test_the_sphere_lands_its_drawn_gap_from_the_robot_and_waits_clear_of_the_path(robot, side):
    s = next(sc for sc in scenes.scenes(SEED, 200) if sc.robot == robot and sc.side == side)
    scenario = scenes.scene_scenario(s)
    model = shared_robot_model(scenario.robot, "test")
    doc = scenes.scenario_document(s)
    frame = doc["robot"]["task_frame"]
    tip = model.frame_position(scenario.q0, frame)
    e = np.array([0.0, 1.0, 0.0])
    values = scenario.obstacles[0].schedule.values
    assert scenario.obstacles[0].schedule.times_ns == (
        0, round(s.jump_time * 1e9), round((s.jump_time + s.hold) * 1e9))
    assert scenario.obstacles[0].radius == s.radius
    assert np.array_equal(values[0], values[2])
    # the landing point, seen from the reference at the jump, is landing_gap from the robot at q0
    shift = s.amplitude * math.sin(2 * math.pi * s.frequency * s.jump_time) * e
    gaps = [d for _, d in model.sphere_distances(scenario.q0, values[1] - shift, s.radius)]
    assert min(gaps) == pytest.approx(s.landing_gap, abs=5e-5)
    # across the sinusoid's axis the sphere sits at the drawn offset from the tool
    assert values[1][0] - tip[0] == pytest.approx(s.cross_x, abs=1e-5)
    assert values[1][2] - tip[2] == pytest.approx(s.cross_z, abs=1e-5)
    # waiting, it is farther than the drawn margin from the tool at its nearest (x_ref = c ± A e)
    wait = [d for _, d in model.sphere_distances(scenario.q0, values[0] - side * s.amplitude * e,
                                                 s.radius)]
    assert min(wait) > s.landing_gap + 0.5 * s.wait_margin
    assert scenario.smoother["obstacle_sides"][1] == -side        # the robot's side along e
    assert np.sign(values[1][1] - (tip[1] + (shift @ e))) == side
    assert scenario.controller["sinusoid_amplitude"] == s.amplitude
    assert scenario.controller["safety_distance"] == s.safety_distance
    assert scenario.duration == s.duration


def _result(index, rates, distances, d_safe=0.03, less=0, failures=0):
    runs = {label: {"max_abs_tau_dot": r, "min_obstacle_distance": d, "rms_tracking_error": 0.01,
                    "less_conservative_steps": less, "qp_failures": failures, "slack_uses": 0,
                    "safe_commands": 0}
            for label, r, d in zip(LABELS, rates, distances)}
    return {"scene": {"index": index, "robot": "lwr", "safety_distance": d_safe}, "runs": runs}


def test_the_counts_and_distributions_of_known_results():
    good = _result(0, [30000, 500, 400, 300, 9000, 3000, 4000, 20000], [0.01] + [0.03] * 7)
    flat = _result(1, [30000, 400, 400, 300, 9000, 3000, 4000, 20000], [-0.002] + [0.0294] * 7)
    low = _result(2, [20000, 500, 400, 300, 9000, 3000, 4000, 20000], [0.01] + [0.0296] * 7,
                  less=3, failures=2)
    s = summarize([good, flat, low])
    c = s["counts"]
    assert c["scene"] == {"ordering_failed": 1, "ratio_below_target": 1,   # flat; 20000/300 < 95
                          "loaded": 3, "loaded_ordering_failed": 1, "loaded_ratio_below_target": 1,
                          "i_not_above_ii": 0, "ii_not_above_iii": 1, "iii_not_above_iv": 0}
    assert c["ii"]["below_safety_distance"] == 1        # 29.4 mm < 30 - 0.5; 29.6 mm is not
    assert c["i"]["below_safety_distance"] == 0         # the raw row is not held to it
    assert c["i"]["into_obstacle"] == 1
    assert c["iv"]["less_conservative"] == 1 and c["iv"]["qp_failure"] == 1
    d = s["distributions"]["iv"]["ratio_to_raw"]
    assert d["median"] == pytest.approx(100.0) and d["worst"] == pytest.approx(20000 / 300)
    assert s["distributions"]["ii"]["max_abs_tau_dot"]["worst"] == 500
    quiet = _result(3, [800, 500, 400, 300, 900, 300, 400, 2000], [0.01] + [0.03] * 7)
    assert summarize([good, quiet])["counts"]["scene"]["loaded"] == 1   # 800 N m/s: not loaded
    m = s["distributions"]["iii"]["safety_margin"]
    assert m["worst"] == pytest.approx(-0.0006) and m["n"] == 3


def test_less_conservative_steps_by_hand():
    real = np.zeros((4, 1, 3))
    smoothed = real.copy()
    smoothed[1, 0] = [0.0, 0.01, 0.0]       # toward the robot (+y side): conservative
    smoothed[2, 0] = [0.0, -0.01, 0.0]      # away from it: less conservative
    smoothed[3, 0] = [0.002, 0.0, 0.0]      # x side -1: away from it
    per_axis = {"obstacle_formulation": "per_axis", "obstacle_sides": [-1, 1, 1]}
    assert less_conservative_steps(real, smoothed, [0.05], np.full((4, 1), 0.05), per_axis) == 2
    sphere = {"obstacle_formulation": "sphere"}
    radii = np.array([[0.05], [0.06], [0.055], [0.05]])    # step 2: 0.055 < 0.05 + 0.01
    assert less_conservative_steps(real, smoothed, [0.05], radii, sphere) == 2   # steps 2, 3


@pytest.mark.parametrize("robot", ["lwr", "panda"])
def test_the_pruned_distance_has_the_full_minimum(robot):
    """nearest_distances (the study's) gives the minimum of obstacle_distance (every step) to the
    bit, equal at each step it computes, and computes fewer steps."""
    s = next(sc for sc in scenes.scenes(SEED, 40) if sc.robot == robot)
    scenario = scenes.scene_scenario(s)
    series = from_record(run_in_process(scenario, method="none", sets={}))
    params = node_parameters(scenario, {}, "none")
    full = analysis.obstacle_distance(series, scenario, params)
    pruned = analysis.nearest_distances(series, scenario, params)
    window = ~np.isnan(full)
    assert np.array_equal(np.isnan(pruned), ~window)
    assert np.nanmin(pruned) == np.nanmin(full)
    computed = window & np.isfinite(pruned)
    assert np.array_equal(pruned[computed], full[computed])
    assert computed.sum() < 0.8 * window.sum()
    # and every step left out is provably above the minimum
    assert np.all(full[window & ~computed] > np.nanmin(full))


def test_the_columns_of_study_json_give_the_results_back():
    good = _result(0, [30000, 500, 400, 300, 9000, 3000, 4000, 20000], [0.01] + [0.03] * 7)
    odd = _result(1, [30000.123456789, 400, 400, 300, 9000, 3000, 4000, 20000], [-0.002] + [0.0294] * 7)
    odd["runs"]["ruckig"] = {"error": "RuntimeError: boom"}
    lost = {"scene": {"index": 2, "robot": "lwr", "safety_distance": 0.03}, "runs": {},
            "error": "ValueError: no landing point"}
    back = from_columns(to_columns([good, odd, lost]))
    assert back[0]["runs"] == good["runs"]
    assert back[1]["runs"]["i"]["max_abs_tau_dot"] == 30000.1          # 6 significant digits
    assert back[1]["runs"]["ruckig"] == {"error": "RuntimeError: boom"}
    assert back[2]["error"] == lost["error"] and back[2]["runs"] == {}
    assert summarize(back[:2])["counts"] == summarize([good, odd])["counts"]


def test_readme_shows_the_committed_study(tmp_path):
    """README's study section is results/study.json's (what `make study` wrote), a study of at
    least 1000 scenes with every row; its figure exists and docs/study.md shows it."""
    path = REPO / "results" / "study.json"
    doc = json.loads(path.read_text())
    assert doc["scenes"] >= 1000 and not doc["failed_scenes"]
    assert [m["label"] for m in doc["methods"]] == [m[0] for m in METHODS]
    assert len(from_columns(doc["results"])) == doc["scenes"]
    copy = tmp_path / "README.md"
    copy.write_text((REPO / "README.md").read_text())
    assert report.sync_readme_study(path, copy) is False, \
        "README's study section differs from results/study.json: " \
        "python -m smooth_constraint_control.study.report --readme-study"
    assert (REPO / "results" / "fig_study.png").is_file()
    assert "(../results/fig_study.png)" in (REPO / "docs" / "study.md").read_text()


def test_a_written_scene_is_a_scenario_file(tmp_path, capsys):
    """`montecarlo --write-scene K` prints scene K as a scenario file (name first) that loads as
    the scene's own scenario."""
    assert montecarlo.main(["--seed", str(SEED), "--write-scene", "3"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("name: study_s7_00003\n")
    path = tmp_path / "scene.yaml"
    path.write_text(text)
    loaded, drawn = scenario_for_run(path), scenes.scene_scenario(scenes.draw(SEED, 3))
    assert loaded.duration == drawn.duration and loaded.controller == drawn.controller
    assert np.array_equal(loaded.obstacles[0].schedule.values, drawn.obstacles[0].schedule.values)

