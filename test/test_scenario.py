"""Scenarios: the shipped E1/E2 files hold the agreed geometry; the previews equal the YAML schedule
at every MPC step, across jumps too; each invalid scenario gives an error naming file and key."""

from __future__ import annotations

import copy

import numpy as np
import pinocchio as pin
import pytest
import yaml

from conftest import REPO
from smooth_constraint_control.contract.bound_msgs import (force_preview_from_msg, force_preview_to_msg,
                                                  obstacle_preview_from_msg, obstacle_preview_to_msg)
from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.scenario import DT, PREVIEW_HORIZON
from smooth_constraint_control.contract.scenario_file import load_scenario
from whole_body_controller.config import ControllerConfig
from smooth_constraint_control.contract.scenario_player import ScenarioPlayer

Q0 = [0.0, -0.6, 0.0, 1.5, 0.0, -1.0416, 0.0]  # the agreed start of E1 and E2


def _raw(name):
    return yaml.safe_load((REPO / "config" / name).read_text())


@pytest.fixture(scope="module")
def tip(lwr):
    """tool_tip position and rotation at q0, computed here with Pinocchio."""
    d = lwr.model.createData()
    pin.framesForwardKinematics(lwr.model, d, np.array(Q0))
    oMf = d.oMf[lwr.frame_id("tool_tip")]
    return oMf.translation.copy(), oMf.rotation.copy()


def test_agreed_start_pose(tip):
    c, R = tip
    assert c == pytest.approx([0.5625, 0.0, 0.2657], abs=5e-4)
    assert R[:, 2] == pytest.approx([0.0, 0.0, -1.0], abs=1e-4)  # tool z straight down


def test_e1_geometry_and_schedule(lwr, tip):
    s = load_scenario("e1_force.yaml", lwr)
    c, _ = tip
    assert s.q0.tolist() == Q0 and not s.qd0.any()
    assert (s.duration, s.dt, s.mpc_step, s.preview_horizon) == (11.0, 0.001, 0.01, 1.5)
    assert (s.n_steps, s.mpc_every, s.horizon_steps) == (11000, 10, 150)
    assert s.box.half_size.tolist() == [0.15, 0.15, 0.05]
    assert s.box.top_center == pytest.approx(c, abs=1e-12)      # tip just touching, centred under it
    assert s.box.center == pytest.approx(c - [0, 0, 0.05], abs=1e-12)
    assert s.box.normal == pytest.approx([0, 0, 1])
    assert s.force_bound_ids == ("contact_normal",) and s.obstacles == ()
    p = ScenarioPlayer(s)
    for t, f in [(0.0, 50.0), (4.999, 50.0), (5.0, 12.0), (5.999, 12.0), (6.0, 16.0), (8.999, 16.0),
                 (9.0, 0.0), (10.999, 0.0)]:
        assert p.force_limits(int(round(t / s.dt))) == pytest.approx([f])
    assert s.controller["force_reference"] == 20.0 and s.controller["task_mode"] == "force"
    assert s.controller["contact_normals"] == pytest.approx(s.box.normal)


def test_e2_geometry_and_floor(lwr, tip):
    c, _ = tip
    s = load_scenario("e2_obstacle.yaml", lwr)
    floor = load_scenario("e2_floor.yaml", lwr)
    assert s.duration == 8.0 and s.obstacle_ids == ("obstacle_1",) and s.obstacle_radii == (0.05,)
    assert s.controller["sinusoid_centre"] == pytest.approx(c)
    assert (s.controller["sinusoid_amplitude"], s.controller["sinusoid_frequency"]) == (0.15, 0.25)
    p, pf = ScenarioPlayer(s), ScenarioPlayer(floor)
    away, near = c + [0, 0.40, 0], c + [0, 0.05, 0]
    for t, where in [(0.0, away), (3.799, away), (3.8, near), (5.799, near), (5.8, away), (7.999, away)]:
        k = int(round(t / s.dt))
        assert p.obstacle_positions(k)[0] == pytest.approx(where, abs=1e-12)
        assert pf.obstacle_positions(k)[0] == pytest.approx(away, abs=1e-12)
    assert {k: v for k, v in floor.controller.items()} == s.controller
    assert floor.name == "e2_floor" and floor.q0.tolist() == s.q0.tolist()


def _zoh(entries, t):
    """Independent zero-order hold over the raw YAML entries, t in integer ns."""
    value = None
    for e in entries:
        if round(e["t"] * 1e9) <= t:
            value = e
    return value


def _resolve(pos, c):
    return np.array(pos) if isinstance(pos, list) else c + np.array(pos.get("offset", [0, 0, 0]))


@pytest.mark.parametrize("name", ["e1_force.yaml", "e2_obstacle.yaml", "e2_floor.yaml"])
def test_previews_equal_the_yaml_schedule_at_every_mpc_step(lwr, tip, name):
    """At every MPC step k of the run: point 0 is the value in force at t_k; every YAML entry in
    (t_k, t_k + N_T] is a point at its exact offset with its value; nothing else; evaluating the
    preview mid-way between breakpoints gives the YAML's zero-order-hold value there."""
    c, _ = tip
    raw = _raw(name)
    s = load_scenario(name, lwr)
    p = ScenarioPlayer(s)
    force = raw.get("schedules", {}).get("force_limits", {})
    obst = raw.get("schedules", {}).get("obstacles", {})
    H = round(raw.get("preview_horizon", PREVIEW_HORIZON) * 1e9)   # the paper's unless set
    jumps_seen = 0
    for k in range(0, s.n_steps, s.mpc_every):
        t0 = k * round(raw.get("dt", DT) * 1e9)
        fp, op = p.force_preview(k), p.obstacle_preview(k)
        assert fp.stamp == op.stamp == pytest.approx(t0 / 1e9, abs=1e-12)
        for prev, scheds in ((fp, force), (op, obst)):
            expect = sorted({t0} | {round(e["t"] * 1e9) for sched in scheds.values()
                                    for e in sched if t0 < round(e["t"] * 1e9) <= t0 + H})
            offsets = np.array([(t - t0) / 1e9 for t in expect])
            jumps_seen += len(expect) - 1
            assert prev.times == pytest.approx(offsets, abs=1e-12)
            assert prev.ids == tuple(scheds)
            for i, sid in enumerate(prev.ids):
                for j, t in enumerate(expect):
                    if prev is fp:
                        assert fp.values[j, i] == _zoh(scheds[sid], t)["value"]
                    else:
                        assert op.positions[j, i] == pytest.approx(
                            _resolve(_zoh(scheds[sid], t)["position"], c), abs=1e-12)
            mids = np.r_[(offsets[:-1] + offsets[1:]) / 2, offsets[-1] + 0.5 * (H / 1e9 - offsets[-1])]
            for tau in mids:
                t_abs_ns = t0 + round(tau * 1e9)
                for i, sid in enumerate(prev.ids):
                    if prev is fp:
                        assert fp.at(fp.stamp + tau)[i] == _zoh(scheds[sid], t_abs_ns)["value"]
                    else:
                        assert op.at(op.stamp + tau)[i] == pytest.approx(
                            _resolve(_zoh(scheds[sid], t_abs_ns)["position"], c), abs=1e-12)
    if name != "e2_floor.yaml":
        assert jumps_seen > 0  # the runs' jumps were inside previews (and were checked)


def test_preview_messages_round_trip_across_a_jump(lwr):
    s = load_scenario("e1_force.yaml", lwr)
    p = ScenarioPlayer(s)
    k = 4990  # t = 4.99 s: the 5.0 s and 6.0 s jumps are in the horizon
    back = force_preview_from_msg(force_preview_to_msg(p.force_preview(k)))
    assert back.stamp == pytest.approx(4.99, abs=1e-12)
    assert back.times == pytest.approx([0.0, 0.01, 1.01], abs=1e-12)
    assert back.values[:, 0].tolist() == [50.0, 12.0, 16.0]
    s2 = load_scenario("e2_obstacle.yaml", lwr)
    p2 = ScenarioPlayer(s2)
    ob = obstacle_preview_from_msg(obstacle_preview_to_msg(p2.obstacle_preview(3700)))
    assert ob.ids == ("obstacle_1",) and ob.times == pytest.approx([0.0, 0.1], abs=1e-12)
    assert ob.positions[1, 0] - ob.positions[0, 0] == pytest.approx([0, -0.35, 0], abs=1e-12)


# -- invalid scenarios -----------------------------------------------------------------------------
def _e2():
    return _raw("e2_obstacle.yaml")


def _e1():
    return _raw("e1_force.yaml")


def _drop(d, *path):
    d = copy.deepcopy(d)
    node = d
    for k in path[:-1]:
        node = node[k]
    del node[path[-1]]
    return d


def _set(d, value, *path):
    d = copy.deepcopy(d)
    node = d
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return d


OBST = ("schedules", "obstacles", "obstacle_1")
FORCE = ("schedules", "force_limits", "contact_normal")

INVALID = [
    ("missing name", lambda: _drop(_e2(), "name"), r"name: missing key"),
    ("missing q0", lambda: _drop(_e2(), "robot", "q0"), r"robot\.q0: missing key"),
    ("missing duration", lambda: _drop(_e1(), "duration"), r"duration: missing key"),
    ("negative duration", lambda: _set(_e2(), -8.0, "duration"), r"duration: must be > 0"),
    ("zero horizon", lambda: _set(_e2(), 0.0, "preview_horizon"), r"preview_horizon: must be > 0"),
    ("negative time", lambda: _set(_e1(), -1.0, *FORCE, 1, "t"), r"contact_normal\[1\]\.t: must be >= 0"),
    ("unsorted times", lambda: _set(_e1(), 4.0, *FORCE, 2, "t"),
     r"schedules\.force_limits\.contact_normal\[2\]\.t: times must increase strictly"),
    ("duplicate time", lambda: _set(_e2(), 3.8, *OBST, 2, "t"), r"obstacle_1\[2\]\.t: times must increase"),
    ("entry without time", lambda: _drop(_e1(), *FORCE, 1, "t"), r"contact_normal\[1\]\.t: missing key"),
    ("schedule not from 0", lambda: _set(_e1(), 0.5, *FORCE, 0, "t"), r"contact_normal\[0\]\.t: a schedule starts at t: 0"),
    ("unknown obstacle id",
     lambda: _set(_e2(), [{"t": 0.0, "position": [2.0, 2.0, 2.0]}], "schedules", "obstacles", "ghost"),
     r"schedules\.obstacles\.ghost: unknown obstacle id"),
    ("obstacle without schedule", lambda: _drop(_e2(), *OBST), r"schedules\.obstacles\.obstacle_1: missing key"),
    ("unknown frame", lambda: _set(_e2(), "flange", *OBST, 0, "position", "relative_to"),
     r"obstacle_1\[0\]\.position\.relative_to: unknown frame 'flange'"),
    ("q0 outside limits", lambda: _set(_e2(), 2.5, "robot", "q0", 1),
     r"robot\.q0\[1\]: joint_2 = 2\.5 rad is outside its limits"),
    ("q0 wrong length", lambda: _set(_e2(), [0.0] * 6, "robot", "q0"), r"robot\.q0: expected a list of 7"),
    ("obstacle inside the robot", lambda: _set(_e2(), {"relative_to": "link_4"}, *OBST, 0, "position"),
     r"obstacle_1\[0\]\.position: obstacle 'obstacle_1' starts inside the robot"),
    ("obstacle on the tool tip", lambda: _set(_e2(), {"relative_to": "tool_tip", "offset": [0, 0.04, 0]},
                                              *OBST, 0, "position"), r"starts inside the robot"),
    ("unknown top-level key", lambda: _set(_e2(), 1.0, "durtion"), r"unknown key\(s\) \['durtion'\]"),
    ("mpc_step not a multiple of dt", lambda: _set(_e2(), 0.0105, "mpc_step"), r"mpc_step: .* not a multiple of dt"),
    ("horizon of 3 MPC steps", lambda: _set(_e2(), 0.03, "preview_horizon"),
     r"preview_horizon: 0\.03 s is not a multiple \(>= 4\) of mpc_step = 0\.01 s"),
    ("horizon not a multiple", lambda: _set(_e2(), 0.305, "preview_horizon"),
     r"preview_horizon: 0\.305 s is not a multiple \(>= 4\) of mpc_step"),
    ("negative force limit", lambda: _set(_e1(), -5.0, *FORCE, 3, "value"), r"contact_normal\[3\]\.value: must be >= 0"),
    ("non-number", lambda: _set(_e1(), "fast", "dt"), r"dt: expected a finite number"),
    ("zero radius", lambda: _set(_e2(), {"radius": 0.0}, "world", "obstacles", "obstacle_1"),
     r"world\.obstacles\.obstacle_1\.radius: must be > 0"),
    ("box without size", lambda: _drop(_e1(), "world", "box", "half_size"), r"world\.box\.half_size: missing key"),
]


@pytest.mark.parametrize("why, make, error", INVALID, ids=[i[0] for i in INVALID])
def test_invalid_scenario_names_file_and_key(lwr, tmp_path, why, make, error):
    path = tmp_path / "bad_scenario.yaml"
    path.write_text(yaml.safe_dump(make()))
    with pytest.raises(ConfigError, match=error) as info:
        load_scenario(path, lwr)
    assert str(info.value).startswith(f"{path}: ")


def test_malformed_and_missing_files(lwr, tmp_path):
    bad = tmp_path / "broken.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match=r"broken\.yaml: malformed YAML"):
        load_scenario(bad, lwr)
    with pytest.raises(ConfigError, match=r"no_such_scenario\.yaml"):
        load_scenario("no_such_scenario.yaml", lwr)
    top = tmp_path / "list.yaml"
    top.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match=r"list\.yaml: \(top level\): expected a mapping"):
        load_scenario(top, lwr)


def test_a_new_scenario_needs_no_code(lwr, tmp_path):
    """Two obstacles with different jump times and a coupled pair of force bounds, from YAML only."""
    doc = _e2()
    doc["world"]["obstacles"]["obstacle_2"] = {"radius": 0.03}
    doc["schedules"]["obstacles"]["obstacle_2"] = [
        {"t": 0.0, "position": [0.3, -0.5, 0.6]}, {"t": 1.005, "position": [0.3, -0.4, 0.6]}]
    doc["schedules"]["force_limits"] = {"f1": [{"t": 0.0, "value": 5.0}],
                                        "f3": [{"t": 0.0, "value": 9.0}, {"t": 0.5, "value": 4.0}]}
    path = tmp_path / "two.yaml"
    path.write_text(yaml.safe_dump(doc))
    s = load_scenario(path, lwr)
    p = ScenarioPlayer(s)
    op = p.obstacle_preview(0)
    assert op.ids == ("obstacle_1", "obstacle_2")
    assert op.times == pytest.approx([0.0, 1.005], abs=1e-12)  # a jump between grid instants
    assert op.positions[1, 1] == pytest.approx([0.3, -0.4, 0.6])
    assert op.positions[1, 0] == pytest.approx(op.positions[0, 0])  # obstacle_1 holds
    fp = p.force_preview(0)
    assert fp.ids == ("f1", "f3") and fp.values.tolist() == [[5.0, 9.0], [5.0, 4.0]]


def test_overrides_are_checked_against_the_node_parameters(lwr):
    s = load_scenario("e2_obstacle.yaml", lwr)
    known = set(s.controller) | {"other"}
    assert s.check_overrides("controller", known) == s.controller
    assert s.check_overrides("controller", known) == s.controller
    with pytest.raises(ConfigError, match=r"e2_obstacle\.yaml: controller\.sinusoid_amplitude: not a parameter"):
        s.check_overrides("controller", known - {"sinusoid_amplitude"})


@pytest.mark.parametrize("name", ["e1_force.yaml", "e2_obstacle.yaml", "e2_floor.yaml"])
def test_controller_overrides_are_controller_parameters(lwr, name):
    """The shipped scenarios only override parameters whole_body_controller declares, with its types."""
    specs = {s.name: s for s in ControllerConfig.specs()}
    s = load_scenario(name, lwr)
    for key, value in s.check_overrides("controller", specs).items():
        assert specs[key].scenario is None, f"{key} is the scenario's, not a section value"
        specs[key].check(value)                     # a value of the parameter's type and range


@pytest.mark.parametrize("horizon, step", [(0.06, 0.02), (0.305, 0.01)])
def test_the_smoother_refuses_the_horizon_a_scenario_refuses(horizon, step):
    """N_T is checked once (contract.scenario.horizon_problem): the smoother's parameter and the
    scenario's key give the same reason."""
    from constraint_smoother.config import SmootherConfig
    from smooth_constraint_control.contract.scenario import horizon_problem
    with pytest.raises(ConfigError) as info:
        SmootherConfig(preview_horizon=horizon, mpc_step=step).check()
    assert str(info.value) == f"preview_horizon {horizon_problem(horizon, step)}"
    assert SmootherConfig(preview_horizon=0.04, mpc_step=0.01).horizon_steps == 4
