# Parameters of the constraint_smoother node. The node's built-in defaults equal these values (a test checks
# it), so it starts with no arguments; pass this file to override:
#   ros2 run smooth_constraint_control constraint_smoother --ros-args --params-file config/smoother.yaml
/**:
  ros__parameters:
    robot_description_file: ""   # URDF path; empty = the package's KUKA LWR 4+
