"""The launcher's pieces without starting a node: the duration override (run_config and the sim's
parameter), the mode's parameters, the sim's start-gate parameter, the completeness check of a
recorded run, the launch file's syntax."""

from __future__ import annotations

import py_compile

import pytest
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from conftest import REPO
from smooth_constraint_control.recording import writer
from smooth_constraint_control.contract import topics as contract
from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.system.bag_check import bag_problems
from smooth_constraint_control.system.run import main as run_main
from smooth_constraint_control.system.run_config import node_overrides, node_parameters, scenario_for_run
from smooth_constraint_control.contract.scenario_file import load_scenario
from smooth_constraint_control.models.robot_model import load_robot_model


def test_duration_override_shortens_or_lengthens_the_run():
    base = load_scenario("e2_obstacle.yaml", load_robot_model())
    assert scenario_for_run("e2_obstacle.yaml").n_steps == base.n_steps == 8000
    short = scenario_for_run("e2_obstacle.yaml", 0.25)
    assert short.n_steps == 250 and short.duration == 0.25
    assert short.obstacles[0].schedule.times_ns == base.obstacles[0].schedule.times_ns
    assert short.mpc_every == base.mpc_every and short.q0.tolist() == base.q0.tolist()
    assert scenario_for_run(base, 9.0).n_steps == 9000          # longer: schedules hold
    assert node_overrides(short, duration=0.25)["sim_bridge"]["duration"] == 0.25
    assert "duration" not in node_overrides(base)["sim_bridge"]
    for bad in (0.0, -1.0, float("nan"), 0.0005, True):
        with pytest.raises(ConfigError, match="duration"):
            scenario_for_run(base, bad)


def test_modes_set_the_three_nodes_consistently():
    sc = load_scenario("e2_obstacle.yaml", load_robot_model())
    lock = node_parameters(sc)
    assert (lock["sim_bridge"]["mode"], lock["constraint_smoother"]["free_running"],
            lock["whole_body_controller"]["lockstep"]) == ("lockstep", False, True)
    # a loaded machine must not fire the wall-clock timeouts of a lockstep run
    assert lock["sim_bridge"]["command_timeout"] > lock["whole_body_controller"]["lockstep_timeout"] >= 5.0
    free = node_parameters(sc, mode="realtime")
    assert (free["sim_bridge"]["mode"], free["constraint_smoother"]["free_running"],
            free["whole_body_controller"]["lockstep"]) == ("realtime", True, False)
    with pytest.raises(ConfigError, match="mode"):
        node_overrides(sc, mode="fast")


def test_sim_start_gate_parameter():
    from sim_bridge.config import SimBridgeConfig
    from smooth_constraint_control.contract.topics import parse_start_gate
    from smooth_constraint_control.contract.errors import ConfigError
    assert parse_start_gate([""]) == {}
    assert parse_start_gate(["/clock=4", "joint_states=recorder+whole_body_controller"]) == {
        "/clock": 4, "joint_states": ("recorder", "whole_body_controller")}
    for bad in (["/clock"], ["/clock=x-y"], ["/clock=-1"], ["=2"], ["clock=a++b"]):
        with pytest.raises(ConfigError, match="start_gate"):
            SimBridgeConfig(start_gate=bad)


def test_the_start_gate_names_each_node_on_each_topic_it_takes_from_the_sim(tmp_path):
    """The gate as written by hand from DESIGN.md's topic table: who subscribes to what the sim
    publishes, and who commands it; the recorder only when there is a bag."""
    from smooth_constraint_control.system.description import describe
    both = "constraint_smoother+whole_body_controller"
    without = describe("e2_obstacle.yaml").node("sim_bridge").parameters["start_gate"]
    assert without == [f"/clock={both}", "joint_states=whole_body_controller",
                       "contact_wrench=whole_body_controller",
                       "constraints/force_limit_preview=constraint_smoother",
                       "constraints/obstacle_preview=constraint_smoother",
                       "effort_controller/commands=whole_body_controller"]
    system = describe("e2_obstacle.yaml", bag=tmp_path / "bag", recorder_params=["compression:=zstd"])
    assert system.names == ["recorder", "constraint_smoother", "whole_body_controller", "sim_bridge"]
    gate = system.node("sim_bridge").parameters["start_gate"]
    assert gate[0] == "/clock=constraint_smoother+recorder+whole_body_controller"
    assert "sim_bridge/diagnostics=recorder" in gate
    assert system.node("recorder").parameters == {"output": str(tmp_path / "bag"),
                                                 "use_sim_time": True, "compression": "zstd"}
    with pytest.raises(ConfigError, match="recorder parameter"):
        describe("e2_obstacle.yaml", bag=tmp_path / "b", recorder_params=["output:=/x"])
    # the smoother's first answer waits for its readers: the controller, and the recorder
    readers = "recorder+whole_body_controller"
    assert system.node("constraint_smoother").parameters["start_gate"] == [
        f"constraints/smoothed_force_limits={readers}", f"constraints/smoothed_obstacles={readers}",
        f"constraints/smoothed_obstacle_radii={readers}"]
    assert describe("e2_obstacle.yaml").node("constraint_smoother").parameters["start_gate"][1] == \
        "constraints/smoothed_obstacles=whole_body_controller"
    # the controller's first command waits for the sim and the recorder
    assert system.node("whole_body_controller").parameters["start_gate"] == [
        "effort_controller/commands=recorder+sim_bridge", "whole_body_controller/diagnostics=recorder"]
    assert describe("e2_obstacle.yaml").node("whole_body_controller").parameters["start_gate"] == [
        "effort_controller/commands=sim_bridge"]


def _bag(path, counts):
    with writer.BagWriter(path) as w:
        w.add_topic(contract.CLOCK, contract.TOPIC_TYPES[contract.CLOCK])
        for k in range(counts):
            w.write(contract.CLOCK, k * 1_000_000, serialize_message(Clock()))
    return path


def test_bag_check_names_what_is_missing(tmp_path):
    sc = scenario_for_run("e2_obstacle.yaml", 0.02)   # 20 steps, 2 MPC steps
    problems = bag_problems(_bag(tmp_path / "b", 15), sc)
    assert "/clock has 15 messages, expected 21" in " ".join(problems)
    assert any("/effort_controller/commands has 0 messages, expected at least 20" in p for p in problems)
    assert any("/constraints/smoothed_obstacles" in p for p in problems)
    assert not any("smoothed_force_limits" in p for p in problems)      # E2 has no force bound
    assert bag_problems(tmp_path / "missing", sc) == [
        f"{tmp_path / 'missing'}: no bag: the recorder received no message"]   # none kept
    (tmp_path / "broken").mkdir()
    [broken] = bag_problems(tmp_path / "broken", sc)
    assert broken.endswith(")") and "no readable metadata.yaml" in broken


def test_launcher_refuses_bad_arguments(tmp_path, capsys):
    assert run_main(["--scenario", "e2_obstacle.yaml", "--duration", "-1"]) == 1
    assert "duration" in capsys.readouterr().err
    assert run_main(["--set", "controller.no_such_parameter=1"]) == 1
    assert "no_such_parameter" in capsys.readouterr().err
    (tmp_path / "exists").mkdir()
    (tmp_path / "exists" / "x").write_text("")
    assert run_main(["--duration", "0.01", "--bag", str(tmp_path / "exists"),
                     "--logs", str(tmp_path / "logs")]) == 1
    assert "exists already" in capsys.readouterr().err
    with pytest.raises(SystemExit):                  # argparse: not a layout
        run_main(["--layout", "split"])
    assert "invalid choice: 'split'" in capsys.readouterr().err
    scenario = scenario_for_run("e2_obstacle.yaml", None)   # run_system(sets=) by node name
    with pytest.raises(ConfigError, match=r"unknown section 'sim_bridge'.*'sim'"):
        node_overrides(scenario, {"sim_bridge": {"middleware_priority": 0}})
    assert node_overrides(scenario, {"sim": {"middleware_priority": 0}})["sim_bridge"][
        "middleware_priority"] == 0


def test_the_layouts_group_every_node_once_the_sims_process_last():
    """processes: one each; composed: one container; a wrong name is a ConfigError, and so is
    the composed switch with another layout."""
    from smooth_constraint_control.system.description import describe, process_groups, resolve_layout
    names = describe("e2_obstacle.yaml", bag="/tmp/x/bag").names
    assert names == ["recorder", "constraint_smoother", "whole_body_controller", "sim_bridge"]
    got = {layout: [(g.name, g.nodes, g.composed) for g in process_groups(names, layout)]
           for layout in ("processes", "composed")}
    assert got["processes"] == [(n, (n,), False) for n in names]
    assert got["composed"] == [("container", tuple(names), True)]
    with pytest.raises(ConfigError, match="layout 'two'"):
        process_groups(names, "two")
    assert resolve_layout("processes", composed=True) == "composed"
    with pytest.raises(ConfigError, match="choose one"):
        resolve_layout("two", composed=True)


def test_launch_file_compiles():
    py_compile.compile(str(REPO / "launch" / "bringup.launch.py"), doraise=True)
