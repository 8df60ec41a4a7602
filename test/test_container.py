"""The composed system (system/container.py): its command line refuses what it cannot run in one
line with exit code 1; a running container shows the system's four nodes in the graph under
their own names, answers a parameter service call of one of them, and on SIGINT stops with
exit 0 and a closed bag. (Its lockstep numbers equal the in-process loop's:
test_system_equality.py::test_e2_over_ros_equals_in_process[composed_3s].)"""

from __future__ import annotations

import signal
import subprocess

import pytest

rclpy = pytest.importorskip("rclpy")
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.msg import ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402

from conftest import stop_process, wait_for  # noqa: E402
from system_support import ThreadedParticipant  # noqa: E402
from smooth_constraint_control.system.container import parse_nodes  # noqa: E402
from smooth_constraint_control.system.description import describe  # noqa: E402
from smooth_constraint_control.system.dds import environment  # noqa: E402
from smooth_constraint_control.system.launcher import param_files  # noqa: E402
from smooth_constraint_control.system.processes import container_command  # noqa: E402


def test_parse_nodes_refuses_unknown_twice_and_no_sim():
    assert parse_nodes(["recorder=a.yaml", "sim_bridge=b.yaml,c.yaml"]) == \
        [("recorder", ["a.yaml"]), ("sim_bridge", ["b.yaml", "c.yaml"])]
    for bad, why in ((["bogus=x.yaml", "sim_bridge=y"], "NAME one of"),
                     (["sim_bridge=a", "sim_bridge=b"], "twice"),
                     (["recorder=a"], "no sim_bridge")):
        with pytest.raises(ValueError, match=why):
            parse_nodes(bad)


def test_a_bad_node_list_or_parameter_is_one_line_and_exit_1(tmp_path):
    files = param_files(describe("e2_obstacle.yaml", method="mpc"), tmp_path)
    bad = tmp_path / "bad_smoother.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    alpha: -1.0\n")
    files["constraint_smoother"] = [*files["constraint_smoother"], bad]
    for cmd in (container_command({"bogus": []}), container_command(files)):
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=environment())
        assert proc.returncode == 1, proc.stderr
        assert "Traceback" not in proc.stderr
        assert [line for line in proc.stderr.splitlines() if "cannot start" in line], proc.stderr


class Graph(ThreadedParticipant):
    def __init__(self):
        super().__init__("container_test_peer")
        self.params = self.node.create_client(SetParameters, "/constraint_smoother/set_parameters")
        self.start()

    def names(self):
        return {n for n, ns in self.node.get_node_names_and_namespaces() if ns == "/"}

    def set_alpha(self, value: float):
        v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
        fut = self.params.call_async(SetParameters.Request(parameters=[ParameterMsg(name="alpha", value=v)]))
        assert wait_for(fut.done, 20.0), "no answer from the composed smoother's parameter service"
        return fut.result().results[0]


def test_the_container_runs_the_systems_nodes_and_stops_on_sigint(spawn, tmp_path):
    system = describe("e2_obstacle.yaml", method="mpc", duration=60.0, bag=tmp_path / "bag")
    (tmp_path / "generated").mkdir()
    files = param_files(system, tmp_path / "generated")
    proc = spawn(container_command(files), env=environment())
    with Graph() as g:
        assert wait_for(lambda: set(system.names) <= g.names(), 60.0), g.names()
        assert g.params.wait_for_service(timeout_sec=30.0)
        ok = g.set_alpha(1e4)
        assert ok.successful, ok.reason
        refused = g.set_alpha(-1.0)
        assert not refused.successful and "alpha" in refused.reason
    assert stop_process(proc, signal.SIGINT, timeout=30.0) == 0
    out = proc.stdout.read()
    assert "Traceback" not in out, out[-3000:]
    assert (tmp_path / "bag" / "metadata.yaml").is_file(), out[-3000:]
