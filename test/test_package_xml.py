"""package.xml is a valid format-3 ament_python manifest that declares every ROS import."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

from catkin_pkg.package import parse_package

from conftest import REPO

CODE_DIRS = ["smooth_constraint_control", "constraint_smoother", "whole_body_controller",
             "sim_bridge", "launch"]


def _imported_top_level_modules() -> set[str]:
    mods = set()
    for d in CODE_DIRS:
        for path in (REPO / d).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.Import):
                    mods |= {a.name.split(".")[0] for a in node.names}
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    mods.add(node.module.split(".")[0])
    return mods


def _is_ros_package(name: str) -> bool:
    """A ROS package installs share/<name>/package.xml (ROS wheels and apt alike)."""
    return (Path(sys.prefix) / "share" / name / "package.xml").exists() or name in {
        "launch", "launch_ros"}  # not available as wheels here; used by launch/*.py only


def test_package_xml_parses_and_is_ament_python():
    pkg = parse_package(str(REPO / "package.xml"))
    pkg.validate()
    assert pkg.name == "smooth_constraint_control"
    assert pkg.package_format == 3
    assert pkg.licenses and pkg.maintainers and "@" in pkg.maintainers[0].email
    assert pkg.get_build_type() == "ament_python"


def test_every_ros_import_is_declared():
    pkg = parse_package(str(REPO / "package.xml"))
    declared = {d.name for d in pkg.exec_depends + pkg.build_export_depends + pkg.build_depends}
    ros_imports = {m for m in _imported_top_level_modules() if _is_ros_package(m)}
    assert "rclpy" in ros_imports  # the scan sees the nodes
    assert ros_imports - declared == set(), "ROS packages imported but not in package.xml"


def test_setup_py_names_the_three_executables():
    """Each through the executables' entry (stop signals first), which runs its node's main."""
    from smooth_constraint_control.system import entry
    text = (REPO / "setup.py").read_text()
    for exe in ("constraint_smoother", "whole_body_controller", "sim_bridge"):
        assert f'"{exe} = smooth_constraint_control.system.entry:{exe}"' in text
        assert entry.EXECUTABLES[exe] == f"{exe}.node" and callable(getattr(entry, exe))
