"""launch/bringup.launch.py builds the launcher's system: the same nodes, the same parameters and
the same start gate (``system.description``), the run's DDS settings, a node failure ending the
launch with exit code 1 and the sim's end shutting it down.

The launch file runs here against stand-ins of the launch API (launch_stand_ins.py).
"""

from __future__ import annotations

import types
from pathlib import Path

import pytest
import yaml

from launch_stand_ins import launch as _launch
from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.paths import config_path
from smooth_constraint_control.system.description import describe
from smooth_constraint_control.system.launcher import param_files
from smooth_constraint_control.system.processes import CONTAINER, END_SETTLE
from smooth_constraint_control.system.run_config import parse_sets

def _files_as_parameters(files) -> dict:
    out = {}
    for f in files:
        for section in yaml.safe_load(Path(f).read_text()).values():
            out.update(section["ros__parameters"])
    return out


@pytest.mark.parametrize("arguments, launcher", [
    ({}, {}),
    ({"bag": "/tmp/x/bag", "method": "mpc_dynamic", "duration": "0.5", "mode": "realtime",
      "set": "smoother.alpha=1e4 sim.real_time_factor=0.5", "record_params": "compression:=zstd"},
     {"bag": "/tmp/x/bag", "method": "mpc_dynamic", "duration": 0.5, "mode": "realtime",
      "sets": parse_sets(["smoother.alpha=1e4", "sim.real_time_factor=0.5"]),
      "recorder_params": ["compression:=zstd"]}),
])
def test_the_launch_file_builds_the_launchers_system(monkeypatch, tmp_path, arguments, launcher):
    _, actions = _launch(monkeypatch, **arguments)
    nodes = [a for a in actions if type(a).__name__ == "Node"]
    system = describe("e2_obstacle.yaml", **launcher)
    assert [n.kwargs["name"] for n in nodes] == system.names
    files = param_files(system, tmp_path)          # what the pip launcher starts each node with
    for node in nodes:
        kw = node.kwargs
        assert kw["package"] == "smooth_constraint_control" and kw["executable"] == kw["name"]
        *config, values = kw["parameters"]
        assert [Path(c) for c in config] == [p for p in files[kw["name"]] if p.parent != tmp_path]
        assert [Path(c) == config_path(Path(c).name) for c in config] == [True] * len(config)
        assert values == _files_as_parameters(files[kw["name"]][len(config):])
    gate = nodes[-1].kwargs["parameters"][-1]["start_gate"]
    assert gate[-1] == "effort_controller/commands=whole_body_controller"
    assert ("recorder" in gate[0]) == ("bag" in arguments)


def test_a_node_failure_ends_the_launch_and_the_sims_end_shuts_it_down(monkeypatch):
    launch_file, actions = _launch(monkeypatch, bag="/tmp/x/bag")
    handlers = {a.args[0].kwargs["target_action"].kwargs["name"]: a.args[0].kwargs["on_exit"]
                for a in actions if type(a).__name__ == "RegisterEventHandler"}
    assert sorted(handlers) == sorted(["recorder", "constraint_smoother", "whole_body_controller",
                                       "sim_bridge"])
    exited = types.SimpleNamespace
    for name, handler in handlers.items():
        with pytest.raises(launch_file.NodeFailed, match=f"{name} exited with -9"):
            handler(exited(returncode=-9), None)
    [timer] = handlers["sim_bridge"](exited(returncode=0), None)
    assert timer.kwargs["period"] == END_SETTLE   # the pip launcher's settle
    [shutdown] = timer.kwargs["actions"]
    assert shutdown.kwargs["event"].kwargs["reason"] == "scenario finished"
    assert handlers["recorder"](exited(returncode=0), None) is None


def test_the_launch_sets_the_runs_dds_profile_unless_one_is_set(monkeypatch):
    for var in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE",
                "ROS_AUTOMATIC_DISCOVERY_RANGE"):
        monkeypatch.delenv(var, raising=False)
    _, actions = _launch(monkeypatch)
    env = {a.args[0]: a.args[1] for a in actions if type(a).__name__ == "SetEnvironmentVariable"}
    assert env == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                   "FASTRTPS_DEFAULT_PROFILES_FILE": str(config_path("fastdds_run_profile.xml"))}
    assert "<address>127.0.0.1</address>" in Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).read_text()
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", "/mine.xml")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    _, actions = _launch(monkeypatch)
    assert not [a for a in actions if type(a).__name__ == "SetEnvironmentVariable"]


def test_composed_the_launch_starts_one_container_with_the_launchers_nodes(monkeypatch, tmp_path):
    """composed:=true: one process (system_container) given NAME=FILES for each node of the
    description, the files holding what the pip launcher's hold; its exit ends the launch."""
    from smooth_constraint_control.system.container import parse_nodes

    launch_file, actions = _launch(monkeypatch, composed="true", bag="/tmp/x/bag", method="mpc")
    [node] = [a for a in actions if type(a).__name__ == "Node"]
    assert node.kwargs["executable"] == "system_container" and "parameters" not in node.kwargs
    specs = parse_nodes(node.kwargs["arguments"])
    system = describe("e2_obstacle.yaml", bag="/tmp/x/bag", method="mpc")
    assert [name for name, _ in specs] == system.names
    files = param_files(system, tmp_path)
    for name, given in specs:
        assert _files_as_parameters(given) == _files_as_parameters(files[name]), name
    registered = [a.args[0] for a in actions if type(a).__name__ == "RegisterEventHandler"]
    [handler] = [h.kwargs["on_exit"] for h in registered if type(h).__name__ == "OnProcessExit"]
    own = {Path(f).parent for _, given in specs for f in given if Path(f).parent.name.startswith("scc_launch_")}
    assert len(own) == 1 and own.pop().is_dir()
    assert not any(type(h).__name__ == "OnShutdown" for h in registered)  # kept until it exits
    [timer] = handler(types.SimpleNamespace(returncode=0), None)
    [shutdown] = timer.kwargs["actions"]
    assert shutdown.kwargs["event"].kwargs["reason"] == "scenario finished"
    # the launch's own files go with the container's process
    assert not any(Path(f).exists() for _, given in specs for f in given
                   if Path(f).parent.name.startswith("scc_launch_"))
    with pytest.raises(launch_file.NodeFailed):
        handler(types.SimpleNamespace(returncode=1), None)


def test_layout_composed_is_composed_true_and_two_layouts_are_refused(monkeypatch):
    """layout:=composed builds what composed:=true builds (one container, the same nodes);
    composed:=true with another layout is the launcher's ConfigError."""
    from smooth_constraint_control.system.container import parse_nodes

    built = {}
    for key, arguments in (("layout", {"layout": "composed"}), ("switch", {"composed": "true"})):
        _, actions = _launch(monkeypatch, bag="/tmp/x/bag", method="mpc", **arguments)
        [node] = [a for a in actions if type(a).__name__ == "Node"]
        built[key] = (node.kwargs["executable"],
                      [name for name, _ in parse_nodes(node.kwargs["arguments"])])
        for f in node.kwargs["arguments"]:
            for path in f.partition("=")[2].split(","):
                if Path(path).parent.name.startswith("scc_launch_"):
                    Path(path).unlink()
    assert built["layout"] == built["switch"] == (
        "system_container", describe("e2_obstacle.yaml", bag="/tmp/x/bag").names)
    with pytest.raises(ConfigError, match="choose one"):
        _launch(monkeypatch, layout="two", composed="true")
    with pytest.raises(ConfigError, match="layout 'two'"):
        _launch(monkeypatch, layout="two")


def test_the_process_environment_is_the_launchers(monkeypatch):
    """Real time: the sim's own process gets description.REALTIME_SIM_ENV (Fast DDS publishing
    from its own thread), as the pip launcher gives it, unless the user set the variable;
    lockstep, the container and the other nodes: nothing of their own."""
    from smooth_constraint_control.system.description import REALTIME_SIM_ENV, process_groups
    monkeypatch.delenv("RMW_FASTRTPS_PUBLICATION_MODE", raising=False)
    assert REALTIME_SIM_ENV == {"RMW_FASTRTPS_PUBLICATION_MODE": "ASYNCHRONOUS"}
    for mode, composed in (("realtime", "false"), ("realtime", "true"), ("lockstep", "false")):
        _, actions = _launch(monkeypatch, mode=mode, composed=composed)
        nodes = [a for a in actions if type(a).__name__ == "Node"]
        system = describe("e2_obstacle.yaml", mode=mode)
        groups = process_groups(system.names, "composed" if composed == "true" else "processes")
        assert [n.kwargs.get("additional_env", {}) for n in nodes] == \
            [system.environment(g) for g in groups]
        assert nodes[-1].kwargs.get("additional_env", {}) == \
            (REALTIME_SIM_ENV if mode == "realtime" and composed == "false" else {})
        assert all("additional_env" not in n.kwargs for n in nodes[:-1])
    monkeypatch.setenv("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")    # the user's own
    _, actions = _launch(monkeypatch, mode="realtime")
    assert all("additional_env" not in a.kwargs for a in actions if type(a).__name__ == "Node")


def test_the_pip_launcher_gives_the_sims_process_its_environment(monkeypatch, tmp_path):
    """run_system starts each process with the run's environment plus its own
    (``SystemDescription.environment``): the sim's own process in real time ASYNCHRONOUS
    publishing, nothing else."""
    from smooth_constraint_control.system import launcher

    class Started(Exception):
        pass

    seen = {}

    def start_process(name, _files, _logs, env, cmd=None):
        seen[name] = env.get("RMW_FASTRTPS_PUBLICATION_MODE")
        if name in ("sim_bridge", CONTAINER):
            raise Started
        return types.SimpleNamespace(stop=lambda: 0)

    monkeypatch.delenv("RMW_FASTRTPS_PUBLICATION_MODE", raising=False)
    monkeypatch.setattr(launcher, "start_process", start_process)
    for mode, layout, sim in (("realtime", "processes", "ASYNCHRONOUS"), ("lockstep", "processes", None),
                              ("realtime", "composed", None)):
        seen.clear()
        with pytest.raises(Started):
            launcher.run_system("e2_obstacle.yaml", duration=0.01, mode=mode, layout=layout,
                                log_dir=tmp_path / f"{mode}_{layout}")
        assert seen.pop("sim_bridge" if layout == "processes" else CONTAINER) == sim
        assert set(seen.values()) <= {None}, seen


def test_bad_launch_arguments_are_named_before_any_node_is_built(monkeypatch, tmp_path):
    """duration:=abc names the argument; a bag folder that exists is refused by the description,
    before the launch builds a node (the pip launcher refuses it the same way)."""
    with pytest.raises(ConfigError, match=r"duration:='abc': not a number of seconds"):
        _launch(monkeypatch, duration="abc")
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "metadata.yaml").write_text("")
    with pytest.raises(ConfigError, match=r"bag .*bag: the bag folder exists already"):
        _launch(monkeypatch, bag=str(tmp_path / "bag"))
