<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>smooth_constraint_control</name>
  <version>0.1.0</version>
  <description>
    Torque-QP whole-body control of a torque-controlled arm under discontinuous but previewable
    constraints, with MPC smoothing of the constraint bounds (Tan, Lau, Liu, Bidaud, Padois,
    ROBIO 2015): constraint_smoother, whole_body_controller and a MuJoCo sim_bridge for the
    KUKA LWR 4+.
  </description>
  <maintainer email="maintainers@smooth-constraint-control.org">smooth_constraint_control maintainers</maintainer>
  <license>Apache-2.0</license>
  <author email="maintainers@smooth-constraint-control.org">smooth_constraint_control founding engineers</author>

  <!-- ROS packages the code imports -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosidl_parser</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <!-- Python libraries by rosdep key. Without a rosdep key (installed with pip from
       requirements/runtime.txt on a Jazzy machine too): mujoco, osqp, daqp, mcap,
       mcap-ros2-support, rosbags, ruckig, imageio-ffmpeg, numba, dask, distributed. -->
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-pil</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
