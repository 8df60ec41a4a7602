"""Bad model input gives one clear error naming the file or the frame."""

from __future__ import annotations

import pytest

from smooth_constraint_control.contract.errors import ModelError
from smooth_constraint_control.models.mujoco_model import arm_spec
from smooth_constraint_control.contract.paths import share_path
from smooth_constraint_control.models.robot_model import load_robot_model


def test_missing_urdf(tmp_path):
    path = tmp_path / "nope.urdf"
    with pytest.raises(ModelError, match=r"nope\.urdf: URDF file not found"):
        load_robot_model(path)


@pytest.mark.parametrize("text, why", [
    ("<robot name='x'><link name='a'>", "XML error"),
    ("<sdf><model/></sdf>", "root element is <sdf>"),
    ("<robot name='x'></robot>", "no <link>"),
    ("<robot name='x'><link name='a'/><joint name='j' type='revolute'><parent link='a'/>"
     "<child link='missing'/><axis xyz='0 0 1'/><limit lower='-1' upper='1' effort='1' velocity='1'/>"
     "</joint></robot>", "malformed URDF"),
])
def test_malformed_urdf(tmp_path, text, why):
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(ModelError) as info:
        load_robot_model(path)
    assert str(path) in str(info.value) and why in str(info.value)
    assert "Traceback" not in str(info.value)


def test_unknown_frame_named(lwr):
    with pytest.raises(ModelError, match=r"frame 'ee_lnk' is not in robot 'kuka_lwr4plus'.*tool_tip"):
        lwr.frame_id("ee_lnk")
    with pytest.raises(ModelError, match="frame 'gripper'"):
        load_robot_model(required_frames=["gripper"])
    with pytest.raises(ModelError, match="frame 'gripper'"):
        arm_spec(lwr, frames=["gripper"])


def test_unknown_joint_named(lwr):
    with pytest.raises(ModelError, match="joint 'joint_8'"):
        lwr.joint_index("joint_8")
    with pytest.raises(ModelError, match="joints to lock not in the URDF: wrist"):
        load_robot_model(locked_joints={"wrist": 0.0})


def test_missing_share_file_names_the_places_searched():
    with pytest.raises(FileNotFoundError, match=r"config/absent\.yaml: not found in any of"):
        share_path("config/absent.yaml")
