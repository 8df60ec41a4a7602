"""Another robot through the system: the Franka Panda of example-robot-data from its stock URDF
(``config/e2_panda.yaml``: its meshes found in the example-robot-data install, the fingers locked,
the task frame ``panda_hand_tcp``), over ROS and in one process, bit-identical; the metrics of its
bag computed on the Panda; a robot's description in each form a scenario may give it; and each
bad robot input refused before any node starts, in one line naming the key and the file."""

from __future__ import annotations

import hashlib
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from smooth_constraint_control.contract import topics as contract
from smooth_constraint_control.contract.errors import ConfigError, ModelError
from smooth_constraint_control.models.mujoco_model import compile_arm
from smooth_constraint_control.models.robot_description import resolve_description
from smooth_constraint_control.models.robot_model import load_robot_model
from smooth_constraint_control.recording import readers
from smooth_constraint_control.study import analysis
from smooth_constraint_control.study.series import from_bag
from smooth_constraint_control.system.closed_loop import run_in_process
from smooth_constraint_control.system.run_config import node_parameters, scenario_for_run
from system_support import RUN, commands_by_stamp, processes_mentioning

PANDA = "e2_panda.yaml"
FINGERS = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}


def test_the_panda_over_ros_equals_in_process_and_its_metrics_are_the_pandas(spawn, tmp_path):
    urdf = resolve_description("example-robot-data:panda")
    before = hashlib.sha256(urdf.read_bytes()).hexdigest()
    bag, duration = tmp_path / "panda", 1.5
    proc = spawn([*RUN, "--scenario", PANDA, "--method", "mpc_dynamic", "--duration",
                  str(duration), "--bag", str(bag), "--logs", str(tmp_path / "logs"),
                  "--layout", "composed"])
    out, _ = proc.communicate(timeout=600)
    assert proc.returncode == 0, out
    assert processes_mentioning(str(tmp_path / "logs")) == []
    cmds = commands_by_stamp(readers.read_mcap(bag, [contract.EFFORT_COMMANDS])[contract.EFFORT_COMMANDS])
    rec = run_in_process(PANDA, method="mpc_dynamic", duration=duration)
    tau_ros = np.array([cmds[k * 1_000_000][0] for k in range(len(rec.t))])
    assert np.array_equal(tau_ros, rec.tau), np.abs(tau_ros - rec.tau).max()
    assert np.ptp(rec.tau, axis=0).max() > 1.0 and rec.controller_fallback.count("none") == len(rec.t)
    assert hashlib.sha256(urdf.read_bytes()).hexdigest() == before     # the stock URDF, untouched
    # the metrics of the bag are computed on the Panda: its distances are the in-process loop's
    # (the world's robot), not the LWR's
    scenario = scenario_for_run(PANDA, duration)
    params = node_parameters(scenario, None, "mpc_dynamic", duration=duration)
    series = from_bag(bag, scenario)
    assert analysis.run_robot(params).name == "panda"
    dist = analysis.obstacle_distance(series, scenario, params, t_start=0.0)
    assert np.allclose(dist, rec.distance, atol=1e-12, rtol=0), np.nanmax(np.abs(dist - rec.distance))
    assert 0.05 < np.nanmin(dist) < 0.5
    # a viewer draws the Panda from the bag: its link meshes as file resources that exist
    from visualization_msgs.msg import Marker
    markers = readers.read_mcap(bag, [contract.ROBOT_MARKERS])[contract.ROBOT_MARKERS][-1][1].markers
    meshes = [m.mesh_resource for m in markers if m.type == Marker.MESH_RESOURCE]
    assert len(meshes) == 9 and all(m.startswith("file://") and Path(m[7:]).is_file()
                                    for m in meshes), meshes
    assert any(m.endswith("/meshes/collision/hand.stl") for m in meshes)


def test_the_pandas_model_in_pinocchio_and_mujoco():
    """Stock URDF: package:// meshes found beside it (Pinocchio's and MuJoCo's), the fingers
    locked in both, 7 torque actuators at the URDF's effort limits."""
    robot = load_robot_model("example-robot-data:panda", locked_joints=FINGERS)
    assert robot.nv == 7 and robot.tip_frame == "panda_hand_tcp"
    assert np.allclose(robot.limits.tau_max, [87, 87, 87, 87, 12, 12, 12])
    meshes = [g.meshPath for g in robot.collision_model.geometryObjects if g.meshPath.endswith(".stl")]
    assert len(meshes) >= 8 and all(Path(m).is_absolute() and Path(m).is_file() for m in meshes)
    mj = compile_arm(robot, frames=["panda_hand_tcp"])
    assert mj.nu == 7 and mj.njnt == 7 and mj.nmesh > 0
    assert np.allclose(mj.actuator_ctrlrange[:, 1], robot.limits.tau_max)


@pytest.mark.parametrize("form", ["path", "file_uri", "relative", "example-robot-data"])
def test_a_robot_description_in_each_form(tmp_path, form):
    lwr = resolve_description("")
    text = lwr.read_text()
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "arm.urdf").write_text(text)
    description = {"path": str(tmp_path / "robots" / "arm.urdf"),
                   "file_uri": (tmp_path / "robots" / "arm.urdf").as_uri(),
                   "relative": "robots/arm.urdf",
                   "example-robot-data": "example-robot-data:ur5"}[form]
    robot = load_robot_model(description, base_dir=tmp_path)
    assert robot.nv == (6 if form == "example-robot-data" else 7)


def _scenario(tmp_path, robot: str, q0="[0.0, -0.6, 0.0, 1.5, 0.0, -1.0416, 0.0]") -> str:
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(f"""\
        name: bad
        duration: 1.0
        robot:
        {textwrap.indent(robot, '  ')}
          q0: {q0}
        """))
    return str(path)


BAD = {
    "no_urdf": ("description: /nowhere/arm.urdf", None, "URDF file not found"),
    "malformed": ("description: {bad}", None, "malformed URDF"),
    "mesh": ("description: {mesh}", None, "mesh 'package://nowhere/link.stl'"),
    "frame": ("task_frame: tool_nowhere", None, "robot.task_frame: frame 'tool_nowhere'"),
    "locked": ("locked_joints: {{a9: 0.0}}", None, "joints to lock not in the URDF: a9"),
    "q0": ("task_frame: tool_tip", "[0.0, -0.6, 0.0, 3.5, 0.0, -1.0416, 0.0]", "robot.q0[3]"),
    "margin": ("description: example-robot-data:panda",
               "[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.02, 0.02]",
               "joint_limit_margin = 0.04 leaves no range inside the limits of panda_finger_joint1"),
}


#: the cases also run through the launcher (the others are the same path: the checks of
#: run_config, before any node starts)
THROUGH_THE_LAUNCHER = ("mesh", "margin")


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_robot_is_one_line_before_any_node_starts(spawn, tmp_path, case):
    robot, q0, words = BAD[case]
    (tmp_path / "bad.urdf").write_text("<robot name='x'><link name='a'></robot")
    lwr = resolve_description("").read_text()
    (tmp_path / "mesh.urdf").write_text(lwr.replace(
        "</link>", "<collision><geometry><mesh filename='package://nowhere/link.stl'/>"
        "</geometry></collision></link>", 1))
    robot = robot.format(bad=tmp_path / "bad.urdf", mesh=tmp_path / "mesh.urdf")
    scenario = _scenario(tmp_path, robot, *([q0] if q0 else []))
    with pytest.raises((ConfigError, ModelError), match=None) as err:
        node_parameters(scenario_for_run(scenario))
    assert words in str(err.value) and str(tmp_path) in str(err.value), str(err.value)
    assert "\n" not in str(err.value)
    if case not in THROUGH_THE_LAUNCHER:
        return
    proc = spawn([*RUN, "--scenario", scenario, "--bag", str(tmp_path / "bag"),
                  "--logs", str(tmp_path / "logs")])
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 1, out
    assert words in out and "Traceback" not in out, out
    assert len([ln for ln in out.splitlines() if ln.strip()]) == 1, out
    assert not (tmp_path / "logs").exists() and not (tmp_path / "bag").exists()


def test_a_node_with_a_bad_robot_parameter_says_so_in_one_line(spawn):
    proc = spawn([sys.executable, "-m", "whole_body_controller.node", "--ros-args",
                  "-p", "robot_description_file:=example-robot-data:no_such_robot"])
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 1 and "no such robot in example-robot-data" in out, out
    assert "Traceback" not in out
