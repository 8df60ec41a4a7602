"""ament_python build of smooth_constraint_control (colcon on a Jazzy install, or pip)."""

import importlib.util
import os
import subprocess
import sys
from glob import glob
from pathlib import Path

from setuptools import Extension, find_packages, setup
from setuptools.command.install import install

PACKAGE = "smooth_constraint_control"


def _cmeel_prefix() -> Path | None:
    """The cmeel prefix of the pinocchio this interpreter imports (pin, coal, Boost there; Eigen
    from cmeel-eigen), if it has the headers (found without importing pinocchio)."""
    spec = importlib.util.find_spec("pinocchio")
    if spec is None or spec.origin is None:
        return None
    # <prefix>/lib/python3.X/site-packages/pinocchio/__init__.py
    prefix = Path(spec.origin).resolve().parents[4]
    if (prefix / "include" / "pinocchio").is_dir() and (prefix / "include" / "eigen3").is_dir():
        return prefix
    return None


def native_extensions() -> list[Extension]:
    """The controller's model update in C++ (whole_body_controller/native/model_update.cpp):
    optional. It is built over the headers and libraries of the pin/coal wheels the package
    imports (the same Pinocchio, hence the same objects); where they or a C++ compiler are
    missing (a Jazzy install with apt's Pinocchio, a machine without g++) the build warns and the
    controller runs its Python path (whole_body_controller/native_update.py)."""
    prefix = _cmeel_prefix()
    if prefix is None:
        print("setup.py: no cmeel prefix with Pinocchio and Eigen headers: the controller's "
              "native model update is not built (its Python path runs)", file=sys.stderr)
        return []
    lib = str(prefix / "lib")
    return [Extension(
        "whole_body_controller._model_update",
        sources=["whole_body_controller/native/model_update.cpp"],
        include_dirs=[str(prefix / "include"), str(prefix / "include" / "eigen3")],
        # what the pinocchio/coal CMake targets of the wheels give their users
        define_macros=[(m, None) for m in (
            "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", "PINOCCHIO_WITH_COLLISION",
            "PINOCCHIO_WITH_HPP_FCL", "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
            "COAL_BACKWARD_COMPATIBILITY_WITH_HPP_FCL", "COAL_HAS_OCTOMAP", "COAL_HAVE_OCTOMAP")]
        + [("BOOST_MPL_LIMIT_LIST_SIZE", "30"), ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
           ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
           # the objects' layout must be the wheels' (x86-64 baseline: 16-byte alignment), also
           # if CFLAGS bring -march=... (Eigen's alignment would follow the ISA)
           ("EIGEN_MAX_ALIGN_BYTES", "16")],
        # -ffp-contract=off: no fused multiply-add even where CFLAGS bring -march=native, so the
        # model update rounds as on every other x86-64 CPU (docs/architecture.md, "Same numbers")
        extra_compile_args=["-std=c++17", "-g0", "-Wno-deprecated-declarations", "-ffp-contract=off"],
        library_dirs=[lib], runtime_library_dirs=[lib],
        libraries=["pinocchio_default", "pinocchio_collision", "coal",
                   f"boost_python{sys.version_info.major}{sys.version_info.minor}"],
        language="c++", optional=True)]


class InstallAndPrecompile(install):
    """``install`` (colcon build, ``pip install`` into a prefix), then the nodes' numba kernels
    compiled into numba's cache beside the installed sources
    (``smooth_constraint_control.system.precompile``): the first start of a node after an install
    takes as long as the next. Not when installing into a staging root (a wheel being built)."""

    def run(self):
        super().run()
        if self.root or os.environ.get("SMOOTH_CONSTRAINT_CONTROL_NO_PRECOMPILE"):
            return
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [self.install_lib] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
        urdf = Path(__file__).resolve().parent / "urdf" / "kuka_lwr4plus.urdf"
        done = subprocess.run([sys.executable, "-P", "-m", f"{PACKAGE}.system.precompile",
                               "--urdf", str(urdf)], env=env, cwd=self.install_lib)
        if done.returncode != 0:
            print("setup.py: the numba kernels were not precompiled: each node compiles them at "
                  "its first start instead", file=sys.stderr)


setup(
    name=PACKAGE,
    cmdclass={"install": InstallAndPrecompile},
    version="0.1.0",
    packages=find_packages(include=[
        PACKAGE, f"{PACKAGE}.*",
        "constraint_smoother", "constraint_smoother.*",
        "whole_body_controller", "whole_body_controller.*",
        "sim_bridge", "sim_bridge.*",
    ]),
    ext_modules=native_extensions(),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.xml")
         + glob("config/*.json") + glob("config/*.rviz")),
        (f"share/{PACKAGE}/urdf", glob("urdf/*.urdf")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    # The ROS 2 wheels (rclpy, messages) are NOT listed here: on a Jazzy install they come from
    # apt (Python 3.12); on the pip path requirements/ros.txt installs them.
    # Python libraries likewise come from requirements/*.txt (pip path) or rosdep (Jazzy path).
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="smooth_constraint_control maintainers",
    maintainer_email="maintainers@smooth-constraint-control.org",
    description="MPC smoothing of discontinuous constraints for torque-QP control (Tan et al. 2015)",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "constraint_smoother = smooth_constraint_control.system.entry:constraint_smoother",
            "whole_body_controller = smooth_constraint_control.system.entry:whole_body_controller",
            "sim_bridge = smooth_constraint_control.system.entry:sim_bridge",
            "recorder = smooth_constraint_control.system.entry:recorder",
            "system_container = smooth_constraint_control.system.entry:system_container",
            "bag_player = smooth_constraint_control.system.entry:bag_player",
        ],
    },
)
