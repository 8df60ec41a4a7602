"""ament_python build of smooth_constraint_control (colcon on a Jazzy install, or pip)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "smooth_constraint_control"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[
        PACKAGE, f"{PACKAGE}.*",
        "constraint_smoother", "constraint_smoother.*",
        "whole_body_controller", "whole_body_controller.*",
        "sim_bridge", "sim_bridge.*",
    ]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.xml")),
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
            "constraint_smoother = constraint_smoother.node:main",
            "whole_body_controller = whole_body_controller.node:main",
            "sim_bridge = sim_bridge.node:main",
            "recorder = smooth_constraint_control.recording.recorder_node:main",
            "system_container = smooth_constraint_control.system.container:main",
            "bag_player = smooth_constraint_control.recording.player_node:main",
        ],
    },
)
