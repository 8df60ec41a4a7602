"""The main job's E2 scenarios (study.rows.E2_TABLES): Table I's (config/e2_onto_tool.yaml) and the
late approach (config/e2_obstacle.yaml), each with its floor; read back through the scenario
loader and checked against the numbers written in the files' headers."""

from __future__ import annotations

import numpy as np
import pytest

from constraint_smoother.config import SmootherConfig
from smooth_constraint_control.contract.scenario_player import ScenarioPlayer
from smooth_constraint_control.study import rows
from smooth_constraint_control.system.run_config import scenario_for_run
from whole_body_controller.config import ControllerConfig


def test_table_i_sphere_jumps_onto_the_tool_at_its_turn():
    s = scenario_for_run("e2_onto_tool.yaml")
    c = np.asarray(s.controller["sinusoid_centre"], float)
    A, f = s.controller["sinusoid_amplitude"], s.controller["sinusoid_frequency"]
    assert (A, f, s.controller["safety_distance"]) == (0.15, 0.2, 0.03)
    # the tool turns at y = -A at t = 3/(4 f) = 3.75 s, just before the jump at 3.8 s
    assert 3.0 / (4.0 * f) == pytest.approx(3.75)
    p = ScenarioPlayer(s)
    wait, land = c + [0, -0.35, 0], c + [0, -0.225, 0]
    for t, where in [(0.0, wait), (3.799, wait), (3.8, land), (5.799, land), (5.8, wait)]:
        assert p.obstacle_positions(round(t / s.dt))[0] == pytest.approx(where, abs=1e-12)
    r = s.obstacle_radii[0]
    turn = c + [0, -A, 0]
    # landed, the sphere's near surface is beyond the turn of the path (on the -y side) by less
    # than the tool's 20 mm probe ball + d_safe: the avoidance row binds there; waiting, it is not
    assert 0.0 < (turn[1] - (land[1] + r)) < 0.02 + 0.03
    assert (turn[1] - (wait[1] + r)) > 0.02 + 0.03 + 0.05
    # the robot is on the +y side of the sphere: the smoother's one side (eq. 19)
    assert list(s.smoother["obstacle_sides"]) == [-1, 1, 1]


@pytest.mark.parametrize("table", rows.E2_TABLES, ids=lambda t: t.prefix)
def test_floor_rows_run_their_table_s_task_with_the_sphere_never_moving(table):
    s, floor = scenario_for_run(table.scenario), scenario_for_run(table.floor_scenario)
    assert floor.controller == s.controller and floor.smoother == s.smoother
    assert floor.q0.tolist() == s.q0.tolist() and floor.duration == s.duration
    p, pf = ScenarioPlayer(s), ScenarioPlayer(floor)
    for k in range(0, s.n_steps, 100):
        assert pf.obstacle_positions(k)[0] == pytest.approx(p.obstacle_positions(0)[0], abs=1e-12)


@pytest.mark.parametrize("name", ["e2_onto_tool.yaml", "e2_onto_tool_floor.yaml"])
def test_sections_are_node_parameters(name):
    s = scenario_for_run(name)
    for section, cls in (("controller", ControllerConfig), ("smoother", SmootherConfig)):
        specs = {p.name: p for p in cls.specs()}
        for key, value in s.check_overrides(section, specs).items():
            assert specs[key].scenario is None
            specs[key].check(value)


def test_every_table_has_the_paper_s_rows():
    for table in rows.E2_TABLES:
        methods = [rows.ROW_BY_KEY[k].method for k in table.keys]
        assert methods == ["none", "mpc", "mpc_dynamic", "mpc_dynamic", "none"]
        assert all(rows.ROW_BY_KEY[k].scenario == table.scenario for k in table.keys[:4])
    # E1 (2 + 4 alternatives), Table I (5 + 4 alternatives), the late approach (5), the Panda (5)
    assert len(rows.ROWS) == len({r.key for r in rows.ROWS}) == 25
    assert [t.paper for t in rows.E2_TABLES] == [True, True, False]
