"""One source per parameter (docs/architecture.md): every node parameter is declared once, in its
node's core config (``contract.parameters``); the node's ROS parameter table, ``config/*.yaml``
and ``docs/parameters.md`` derive from it; a name, a value or a scenario value that is not the
config's is refused, at start-up and on a running node alike."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest
import yaml

from conftest import REPO
from constraint_smoother.config import SmootherConfig
from sim_bridge.config import SimBridgeConfig
from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.scenario import SCENARIO_KEYS
from smooth_constraint_control.contract.scenario_file import read_scenario_header
from smooth_constraint_control.recording.config import PlayerConfig, RecorderConfig
from smooth_constraint_control.system import param_docs
from smooth_constraint_control.system.run_config import node_overrides, parse_sets, scenario_for_run
from whole_body_controller.config import ControllerConfig

CONFIGS = (ControllerConfig, SmootherConfig, SimBridgeConfig, RecorderConfig, PlayerConfig)
PACKAGES = ("smooth_constraint_control", "constraint_smoother", "whole_body_controller", "sim_bridge")


def _package_modules():
    for top in PACKAGES:
        yield from (REPO / top).rglob("*.py")


def _calls(path: Path, name: str) -> list[int]:
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call):
            f = node.func
            if (isinstance(f, ast.Name) and f.id == name) or (isinstance(f, ast.Attribute) and f.attr == name):
                out.append(node.lineno)
    return out


def test_parameters_are_declared_in_the_core_configs_only():
    """``parameter(...)`` fields live in the components' config modules; only node_support
    declares ROS parameters (from them); no module keeps a parameter table of its own."""
    for path in _package_modules():
        rel = path.relative_to(REPO).as_posix()
        if _calls(path, "parameter"):
            assert rel.endswith("config.py"), f"{rel}: a parameter outside a core config"
        if _calls(path, "declare_parameter") or _calls(path, "declare_parameters"):
            assert rel == "smooth_constraint_control/node_support/parameters.py", \
                f"{rel}: declares ROS parameters itself"
        assert "PARAMS = [" not in path.read_text(), f"{rel}: a parameter table beside the config"


@pytest.mark.parametrize("cls", CONFIGS, ids=lambda c: c.__name__)
def test_every_spec_is_consistent(cls):
    specs = cls.specs()
    assert specs and len({s.name for s in specs}) == len(specs)
    for s in specs:
        assert s.description.strip(), s.name
        s.check(s.default)                          # the default is a value of its own type, in range
        assert s.scenario is None or s.scenario in SCENARIO_KEYS
    cfg = cls()
    assert cls.from_parameters(cfg.parameters()) == cfg        # ROS values round trip


def test_the_derived_files_are_generated_from_the_configs():
    """docs/parameters.md and config/*.yaml equal the generator's output (regenerate with
    ``python -m smooth_constraint_control.system.param_docs``)."""
    for rel, text in param_docs.generated().items():
        assert (REPO / rel).read_text() == text, f"{rel} is stale: run system.param_docs"


@pytest.mark.parametrize("exe, cls, rel", [n for n in param_docs.NODES if n[2]],
                         ids=lambda v: v if isinstance(v, str) else "")
def test_each_yaml_holds_exactly_the_defaults(exe, cls, rel):
    values = yaml.safe_load((REPO / rel).read_text())["/**"]["ros__parameters"]
    assert set(values) == {s.name for s in cls.specs() if s.scenario is None}
    for s in cls.specs():
        if s.scenario is None:
            assert values[s.name] == s.default and type(values[s.name]) is type(s.default), s.name
    assert cls.from_parameters(values) == cls()
    doc = (REPO / "docs" / "parameters.md").read_text()
    for s in cls.specs():
        assert f"| `{s.name}` |" in doc


def test_unknown_names_and_bad_values_are_refused():
    with pytest.raises(ConfigError, match="unknown parameter.*kp_postion"):
        ControllerConfig.from_parameters({"kp_postion": 100.0})
    with pytest.raises(ConfigError, match=r"kp_position = 1000000000000.0: above its maximum 1e\+06"):
        ControllerConfig.from_parameters({"kp_position": 1e12})
    with pytest.raises(ConfigError, match="method = 'magic': one of"):
        SmootherConfig(method="magic")
    with pytest.raises(ConfigError, match="expected a number"):
        ControllerConfig(kp_position="fast")
    sc = scenario_for_run("e2_obstacle.yaml")
    with pytest.raises(ConfigError, match="has no parameter 'nope'"):
        node_overrides(sc, parse_sets(["controller.nope=1"]))
    with pytest.raises(ConfigError, match="--set controller: kp_position = -1: below its minimum 0"):
        node_overrides(sc, parse_sets(["controller.kp_position=-1"]))


def test_the_scenario_values_are_written_once_and_a_mismatch_is_refused(tmp_path):
    """The timing, the obstacles and the force bounds are the scenario's: the launcher hands them
    to every node, and neither a --set nor a scenario section can give a node another value."""
    sc = scenario_for_run("e2_obstacle.yaml")
    over = node_overrides(sc)
    header = read_scenario_header("e2_obstacle.yaml")
    for node, name, key in (("whole_body_controller", "dt", "dt"),
                            ("whole_body_controller", "mpc_step", "mpc_step"),
                            ("constraint_smoother", "mpc_step", "mpc_step"),
                            ("constraint_smoother", "preview_horizon", "preview_horizon"),
                            ("constraint_smoother", "obstacle_ids", "obstacle_ids")):
        assert over[node][name] == (list(header.value(key)) if isinstance(header.value(key), tuple)
                                    else header.value(key)), (node, name)
    for item in ("smoother.mpc_step=0.02", "controller.dt=0.002", "smoother.preview_horizon=1.0",
                 "controller.obstacle_radii=[0.1]"):
        with pytest.raises(ConfigError, match="the scenario's"):
            node_overrides(sc, parse_sets([item]))
    bad = tmp_path / "bad.yaml"
    doc = yaml.safe_load((REPO / "config" / "e2_obstacle.yaml").read_text())
    doc["controller"]["obstacle_ids"] = ["obstacle_1"]
    bad.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match=r"controller\.obstacle_ids: the scenario's obstacle_ids"):
        node_overrides(scenario_for_run(bad))
    with pytest.raises(ConfigError, match="mpc_step = 0.02 disagrees with the scenario e2_obstacle.yaml"):
        SmootherConfig(mpc_step=0.02).check_scenario(header, "constraint_smoother")
    ControllerConfig.from_parameters(over["whole_body_controller"]).check_scenario(header)


WITH_SCENARIO = ["-p", "scenario_file:=e2_obstacle.yaml"]


@pytest.mark.parametrize("exe, args, words", [
    ("constraint_smoother", [*WITH_SCENARIO, "-p", "mpc_step:=0.02"],
     ["mpc_step = 0.02", "disagrees with the scenario e2_obstacle.yaml"]),
    ("whole_body_controller", [*WITH_SCENARIO, "-p", "obstacle_ids:=[other]",
                               "-p", "obstacle_radii:=[0.1]"],
     ["obstacle_ids = ['other']", "disagrees with the scenario"]),
    ("sim_bridge", [*WITH_SCENARIO, "-p", "task_frame:=link_7"],
     ["task_frame = link_7", "disagrees with the scenario"]),
    ("whole_body_controller", ["-p", "kp_position:=-5.0"], ["kp_position"]),
    ("constraint_smoother", ["-p", "scenario_file:=/nonexistent.yaml"], ["/nonexistent.yaml"]),
])
def test_a_node_started_by_hand_with_disagreeing_values_refuses_in_one_line(spawn, exe, args, words):
    """With a scenario_file its values are the scenario's: another one set by hand is refused
    (without one they are the node's own: test_examples.py, test_node_standalone below)."""
    proc = spawn([str(Path(sys.executable).parent / exe), "--ros-args", *args])
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 1, out
    lines = [line for line in out.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"{exe}: cannot start:"), out
    for w in words:
        assert w in lines[0], out


# -- the nodes' ROS parameters are the configs' ---------------------------------------------------
@pytest.fixture
def ros_context():
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def _nodes(tmp_path, scenario: str = ""):
    from rclpy.parameter import Parameter

    from constraint_smoother.node import ConstraintSmootherNode
    from sim_bridge.node import SimBridgeNode
    from smooth_constraint_control.recording.player_node import BagPlayer
    from smooth_constraint_control.recording.recorder_node import Recorder
    from smooth_constraint_control.recording.writer import BagWriter
    from whole_body_controller.node import WholeBodyControllerNode

    if not (tmp_path / "empty").exists():
        BagWriter(tmp_path / "empty").close()
    given = [Parameter("scenario_file", value=scenario)] if scenario else []
    return [(WholeBodyControllerNode, ControllerConfig, given),
            (ConstraintSmootherNode, SmootherConfig, given),
            (SimBridgeNode, SimBridgeConfig, [*given, Parameter("startup_timeout", value=0.001),
                                              Parameter("duration", value=0.002)]),
            (Recorder, RecorderConfig, [Parameter("output", value=str(tmp_path / "bag"))]),
            (BagPlayer, PlayerConfig, [Parameter("bag", value=str(tmp_path / "empty"))])]


@pytest.mark.parametrize("scenario", ["", "e2_obstacle.yaml"], ids=["no_scenario", "scenario"])
def test_each_node_declares_its_config(ros_context, tmp_path, scenario):
    """Names, descriptions, read-only flags, ranges and values of every node's ROS parameters are
    its config's: without a scenario file every one at its default, with one the scenario-bound
    ones at the scenario's values."""
    header = read_scenario_header(scenario) if scenario else None
    for node_cls, cls, overrides in _nodes(tmp_path, scenario):
        node = node_cls(context=ros_context, parameter_overrides=overrides)
        try:
            specs = cls.specs()
            given = {p.name for p in overrides}
            declared = set(node._parameters) - {"use_sim_time", "start_type_description_service"}
            assert declared == {s.name for s in specs}, node_cls.__name__
            descs = node.describe_parameters([s.name for s in specs])
            for s, d in zip(specs, descs):
                assert d.description == s.description and d.read_only == (not s.live), s.name
                if s.kind is float and s.min is not None:
                    assert d.floating_point_range[0].from_value == s.min, s.name
                if s.name in given:
                    continue
                want = s.encode(s.check(header.value(s.scenario))) \
                    if s.scenario and header is not None else s.default
                got = node.get_parameter(s.name).value
                assert (list(got) if isinstance(got, (list, tuple)) or hasattr(got, "tolist") else got) \
                    == want, (node_cls.__name__, s.name)
        finally:
            node.destroy_node()


def test_a_live_change_goes_the_start_up_way(ros_context):
    """On a running controller: what start-up refuses is refused (range, a check across fields),
    a fixed parameter is read-only, and success means applied."""
    from rclpy.parameter import Parameter

    from whole_body_controller.node import WholeBodyControllerNode
    node = WholeBodyControllerNode(context=ros_context)
    try:
        def set_(name, value):
            return node.set_parameters([Parameter(name, value=value)])[0]

        r = set_("kp_position", 1e12)             # refused by its descriptor's range already
        assert not r.successful and "out of range" in r.reason
        r = set_("joint_limit_dt", 0.0005)
        assert not r.successful and "larger than dt" in r.reason
        for name, value in (("sinusoid_axis", [float("nan"), 1.0, 0.0]), ("lockstep", False),
                            ("qp_solver", "osqp"), ("mpc_step", 0.02)):
            r = set_(name, value)
            assert not r.successful and "read-only" in r.reason, name
        assert node.runtime.controller.frame_task.kp_pos == 400.0     # nothing applied
        r = set_("kp_position", 300.0)
        assert r.successful
        assert node.config.kp_position == 300.0 and node.runtime.controller.frame_task.kp_pos == 300.0
        assert node.get_parameter("kp_position").value == 300.0
        r = set_("bound_timeout", 0.2)
        assert r.successful and node.runtime.bounds.timeout == 0.2
    finally:
        node.destroy_node()
