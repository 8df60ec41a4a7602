# Parameters of the sim_bridge node. The node's built-in defaults equal these values (a test checks
# it), so it starts with no arguments; pass this file to override:
#   ros2 run smooth_constraint_control sim_bridge --ros-args --params-file config/sim_bridge.yaml
/**:
  ros__parameters:
    robot_description_file: ""   # URDF path; empty = the package's KUKA LWR 4+
