# Parameters of the whole_body_controller node. The node's built-in defaults equal these values (a test checks
# it), so it starts with no arguments; pass this file to override:
#   ros2 run smooth_constraint_control whole_body_controller --ros-args --params-file config/controller.yaml
/**:
  ros__parameters:
    robot_description_file: ""   # URDF path; empty = the package's KUKA LWR 4+
