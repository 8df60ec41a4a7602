"""smooth_constraint_control: code shared by the three nodes (no ROS import here).

- :mod:`.paths`: where the package's share files (URDF, config, launch) are, installed or not.
- :mod:`.robot_model`: the one robot model (URDF) loaded into Pinocchio, with clear errors.
- :mod:`.mujoco_model`: the same URDF compiled by MuJoCo (``MjSpec.from_file``) with torque actuators.
"""

PACKAGE_NAME = "smooth_constraint_control"
