"""The robot a node runs, as its parameters: declared once here for the controller and the sim
(``contract.parameters``); a scenario's ``robot:`` section gives their values
(:class:`~.scenario.RobotSpec`), a node without a scenario takes its own."""

from __future__ import annotations

from dataclasses import dataclass

from .parameters import NodeConfig, parameter
from .scenario import RobotSpec


@dataclass(frozen=True)
class RobotParameters(NodeConfig):
    """The robot a node runs, as its parameters (the controller's and the sim's, declared once);
    a scenario's ``robot:`` section gives their values (:class:`~.scenario.RobotSpec`)."""

    robot_description_file: str = parameter(
        "", "the robot's URDF: a path, a file:// or package:// URI, or example-robot-data:<name> "
        "(e.g. example-robot-data:panda); empty = the package's KUKA LWR 4+",
        scenario="robot_description")
    mesh_paths: tuple = parameter(
        [""], "folders holding the packages of the URDF's package:// meshes (the folders above "
        "the URDF, the ament index and ROS_PACKAGE_PATH are searched after them); [''] = none",
        none=True, scenario="mesh_paths")
    locked_joints: tuple = parameter(
        [""], "joints held at a position, removed from q (gripper fingers): 'joint=position' "
        "each [rad or m]; [''] = none", none=True, scenario="locked_joints")
    task_frame: str = parameter(
        "", "frame of the position/orientation task; empty = the URDF's tip (the last frame on "
        "its last joint)", scenario="task_frame")
    contact_frames: tuple = parameter(
        [""], "frames in contact (one 3-D force each, E1); [''] = the task frame", none=True,
        scenario="contact_frames")

    def check(self) -> None:
        self.robot_spec().locked          # a malformed 'joint=position' is refused here

    def robot_spec(self) -> RobotSpec:
        """The robot of these parameters, as a scenario writes it."""
        return RobotSpec(self.robot_description_file, tuple(self.mesh_paths),
                         tuple(self.locked_joints), self.task_frame, tuple(self.contact_frames))
