"""smooth_constraint_control: what the three nodes share, by floor (docs/architecture.md).

- :mod:`.contract` (floor 0, no ROS import): topics, bounds and their messages, scenarios,
  parameters, the robot's parameters, errors, share-file paths.
- :mod:`.models`, :mod:`.qp_support` (floor 1, no rclpy): the robot in Pinocchio and MuJoCo
  from its URDF; the QP solves' shared pieces (DAQP, OSQP, the fixed-order products).
- :mod:`.node_support` (floor 1, imports rclpy): parameters, start and stop, spinning, the start
  gate, the serialized per-step messages, real-time scheduling.
- :mod:`.recording` (floor 2, imports rclpy): rosbag2/MCAP bags, the recorder and the player.
- :mod:`.system` (floor 3): the launcher, the in-process closed loop, the container.
- :mod:`.study` (floor 4): the experiments, their metrics, figures and videos.
"""

PACKAGE_NAME = "smooth_constraint_control"
