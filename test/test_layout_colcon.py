"""A real colcon build of the package in a temporary workspace, then the installed layout as a
Jazzy user meets it: ament index, share/ files, lib/<package>/ executables started the way
``ros2 run`` starts them, visible on the ROS graph, stopped by SIGINT with exit code 0."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from conftest import REPO, wait_for

PKG = "smooth_constraint_control"
EXECUTABLES = ["constraint_smoother", "whole_body_controller", "sim_bridge"]
IGNORE = shutil.ignore_patterns(".venv", ".git", "build", "install", "log", "results",
                                "__pycache__", "*.egg-info", ".pytest_cache")


def _env() -> dict:
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.pop("AMENT_PREFIX_PATH", None)
    env.pop("COLCON_PREFIX_PATH", None)
    return env


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    ws = tmp_path_factory.mktemp("colcon_ws")
    shutil.copytree(REPO, ws / "src" / PKG, ignore=IGNORE)
    colcon = str(Path(sys.executable).parent / "colcon")
    listed = subprocess.run([colcon, "list"], cwd=ws, env=_env(), capture_output=True, text=True)
    assert listed.returncode == 0, listed.stderr
    build = subprocess.run([colcon, "build", "--packages-select", PKG], cwd=ws, env=_env(),
                           capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout + build.stderr
    return ws, listed.stdout, build.stdout


def _sourced(ws: Path, command: str, **kwargs):
    script = f"source '{ws}/install/setup.bash' && {command}"
    return subprocess.run(["bash", "-c", script], cwd=ws, env=_env(), capture_output=True,
                          text=True, **kwargs)


def test_colcon_identifies_ament_python(workspace):
    _, listed, build = workspace
    line = next(ln for ln in listed.splitlines() if ln.startswith(PKG))
    assert line.rstrip().endswith("(ros.ament_python)"), line
    assert f"Finished <<< {PKG}" in build


def test_ament_index_and_share_files(workspace):
    ws, _, _ = workspace
    check = textwrap.dedent(f"""
        import os, whole_body_controller
        from ament_index_python.packages import get_package_prefix, get_package_share_directory
        prefix = get_package_prefix('{PKG}')
        share = get_package_share_directory('{PKG}')
        print(prefix); print(share); print(whole_body_controller.__file__)
    """)
    out = _sourced(ws, f"python -c \"{check}\"")
    assert out.returncode == 0, out.stderr
    prefix, share, module = out.stdout.split()
    install = ws / "install"
    assert Path(prefix).resolve() == (install / PKG).resolve()
    share = Path(share)
    assert share == Path(prefix) / "share" / PKG
    assert Path(module).resolve().is_relative_to(install.resolve()), "imports the installed code"
    for rel in ["package.xml", "urdf/kuka_lwr4plus.urdf", "config/controller.yaml",
                "config/smoother.yaml", "config/sim_bridge.yaml", "launch/bringup.launch.py"]:
        assert (share / rel).is_file(), rel
    marker = Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / PKG
    assert marker.is_file()
    # the package finds its URDF through the ament index once installed
    out = _sourced(ws, "python -c 'from smooth_constraint_control.contract.paths import default_urdf; "
                       "print(default_urdf())'")
    assert out.returncode == 0, out.stderr
    assert Path(out.stdout.strip()) == share / "urdf" / "kuka_lwr4plus.urdf"


def test_the_install_step_precompiled_the_kernels(workspace):
    """setup.py's install step compiled the numba kernels into numba's cache beside the installed
    sources (system/precompile.py): a node's first start loads them instead of compiling them."""
    ws, _, build = workspace
    site = next((ws / "install" / PKG / "lib").glob("python3*/site-packages"))
    for module in ("whole_body_controller/compiled", "constraint_smoother/solvers/compiled_box_qp"):
        folder = site / Path(module).parent / "__pycache__"
        index = list(folder.glob(f"{Path(module).name}.*.nbi"))
        data = list(folder.glob(f"{Path(module).name}.*.nbc"))
        assert index and data, f"no numba cache for {module} in {folder}"


PARAMS_FILE = {"constraint_smoother": "smoother.yaml", "whole_body_controller": "controller.yaml",
               "sim_bridge": "sim_bridge.yaml"}


@pytest.mark.parametrize("exe", EXECUTABLES)
def test_executable_runs_like_ros2_run(workspace, exe, spawn):
    """Each executable as README starts it from an install: ``ros2 run``'s path, with the
    generated parameter file of the install's share folder (``--params-file "$(ros2 pkg prefix
    ...)/share/.../config/<node>.yaml"``)."""
    ws, _, _ = workspace
    path = ws / "install" / PKG / "lib" / PKG / exe
    assert path.is_file() and os.access(path, os.X_OK)
    params = ws / "install" / PKG / "share" / PKG / "config" / PARAMS_FILE[exe]
    assert params.is_file()
    name = f"layout_{exe}_{os.getpid()}"
    proc = spawn(["bash", "-c", f"source '{ws}/install/setup.bash' && exec '{path}' "
                                f"--ros-args --params-file '{params}' -r __node:={name}"], env=_env())
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        probe = rclpy.create_node(f"probe_{os.getpid()}", context=ctx)
        seen = wait_for(lambda: name in probe.get_node_names() or proc.poll() is not None, 30.0)
        assert proc.poll() is None, proc.stdout.read()
        assert seen and name in probe.get_node_names()
        probe.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(120) == 0, proc.stdout.read()
