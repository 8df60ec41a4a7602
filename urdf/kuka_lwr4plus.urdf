<?xml version="1.0"?>
<!--
  KUKA LWR 4+ (LBR 4+), 7 DoF, for smooth_constraint_control.
  Written from shared/reference/kuka_lwr4plus.md; this file is the ONE robot model source:
  Pinocchio loads it directly, MuJoCo compiles it with MjSpec.from_file() and adds actuators,
  sites and the world at run time (sim_bridge), there is no second hand-kept model.

  Kinematics:  S2 frames (kuka-isir/rtt_lwr @659fabe), every joint a +z translation, rpy 0.
  Inertials:   S2 (SolidWorks export, uniform density), link frames of S2, inertia about the COM.
               The sign of iyz is FLIPPED with respect to S2 for links 1-6: the reference sheet
               (section 2) found S2's sign opposite to the mesh geometry (a SolidWorks export
               pitfall); the values here follow the meshes. Total mass 13.63 kg (sheet).
  Limits:      position/velocity/effort from S1 ("values from the kuka manuals"), sheet section 3.
  Friction, damping: none modelled (0), the sheet found no credible values (section 4).
  Collision:   S1 primitives (spheres r 0.07 / cylinders r 0.07 along each segment, wrist sphere
               r 0.08), moved into S2 frames (+0.008 m on link_1, +0.0085 m on link_3, link_5).
               Visual = collision (no meshes).
  Tool:        a rigid, massless probe on the flange (stick r 0.012 m, spherical tip r 0.02 m
               centred 0.08 m above the flange). Frame "tool_tip" is the outermost point of the
               tip (0.10 m above the flange, z out of the flange): the contact and tracking frame.
-->
<robot name="kuka_lwr4plus">
  <link name="link_0">
    <inertial>
      <origin xyz="-0.000638 5e-06 0.048229" rpy="0 0 0"/>
      <mass value="1.2103"/>
      <inertia ixx="0.0026256" iyy="0.0028072" izz="0.00307" ixy="-5.28e-07" ixz="3.78e-05" iyz="-2.57e-07"/>
    </inertial>
    <visual name="link_0_visual_0">
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.11"/></geometry>
    </visual>
    <collision name="link_0_collision_0">
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.11"/></geometry>
    </collision>
  </link>
  <link name="link_1">
    <inertial>
      <origin xyz="0 0.023327 0.118146" rpy="0 0 0"/>
      <mass value="2.3034"/>
      <inertia ixx="0.0156081" iyy="0.0153468" izz="0.0044074" ixy="5.97e-08" ixz="-1.65e-07" iyz="-0.0031917"/>
    </inertial>
    <visual name="link_1_visual_0">
      <origin xyz="0 0 0.008" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </visual>
    <visual name="link_1_visual_1">
      <origin xyz="0 0.06 0.208" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </visual>
    <visual name="link_1_visual_2">
      <origin xyz="0 0.03 0.108" rpy="-0.291 0 0"/>
      <geometry><cylinder radius="0.07" length="0.208"/></geometry>
    </visual>
    <collision name="link_1_collision_0">
      <origin xyz="0 0 0.008" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision name="link_1_collision_1">
      <origin xyz="0 0.06 0.208" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision name="link_1_collision_2">
      <origin xyz="0 0.03 0.108" rpy="-0.291 0 0"/>
      <geometry><cylinder radius="0.07" length="0.208"/></geometry>
    </collision>
  </link>
  <link name="link_2">
    <inertial>
      <origin xyz="1e-06 -0.032746 0.073656" rpy="0 0 0"/>
      <mass value="2.3034"/>
      <inertia ixx="0.0142349" iyy="0.014132" izz="0.0042479" ixy="-3.74e-08" ixz="1.71e-07" iyz="-0.0022809"/>
    </inertial>
    <visual name="link_2_visual_0">
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </visual>
    <visual name="link_2_visual_1">
      <origin xyz="0 -0.06 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </visual>
    <visual name="link_2_visual_2">
      <origin xyz="0 -0.03 0.1" rpy="-0.291 0 0"/>
      <geometry><cylinder radius="0.07" length="0.208"/></geometry>
    </visual>
    <collision name="link_2_collision_0">
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision name="link_2_collision_1">
      <origin xyz="0 -0.06 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision name="link_2_collision_2">
      <origin xyz="0 -0.03 0.1" rpy="-0.291 0 0"/>
      <geometry><cylinder radius="0.07" length="0.208"/></geometry>
    </collision>
  </link>
  <link name="link_3">
    <inertial>
      <origin xyz="-1e-06 -0.02333 0.11815" rpy="0 0 0"/>
      <mass value="2.3034"/>
      <inertia ixx="0.0156098" iyy="0.0153477" izz="0.0044071" ixy="4.75e-08" ixz="1.18e-07" iyz="0.0031922"/>
    </inertial>
    <visual name="link_3_visual_0">
      <origin xyz="0 0 0.0085" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </visual>
    <visual name="link_3_visual_1">
      <origin xyz="0 -0.06 0.2085" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </visual>
    <visual name="link_3_visual_2">
      <origin xyz="0 -0.03 0.1085" rpy="0.291 0 0"/>
      <geometry><cylinder radius="0.07" length="0.208"/></geometry>
    </visual>
    <collision name="link_3_collision_0">
      <origin xyz="0 0 0.0085" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision name="link_3_collision_1">
      <origin xyz="0 -0.06 0.2085" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision name="link_3_collision_2">
      <origin xyz="0 -0.03 0.1085" rpy="0.291 0 0"/>
      <geometry><cylinder radius="0.07" length="0.208"/></geometry>
    </collision>
  </link>
  <link name="link_4">
    <inertial>
      <origin xyz="0 0.032744 0.073659" rpy="0 0 0"/>
      <mass value="2.3034"/>
      <inertia ixx="0.0142337" iyy="0.0141316" izz="0.0042482" ixy="-5.89e-08" ixz="-1.57e-07" iyz="0.0022806"/>
    </inertial>
    <visual name="link_4_visual_0">
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </visual>
    <visual name="link_4_visual_1">
      <origin xyz="0 0.06 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </visual>
    <visual name="link_4_visual_2">
      <origin xyz="0 0.03 0.1" rpy="0.291 0 0"/>
      <geometry><cylinder radius="0.07" length="0.208"/></geometry>
    </visual>
    <collision name="link_4_collision_0">
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision name="link_4_collision_1">
      <origin xyz="0 0.06 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision name="link_4_collision_2">
      <origin xyz="0 0.03 0.1" rpy="0.291 0 0"/>
      <geometry><cylinder radius="0.07" length="0.208"/></geometry>
    </collision>
  </link>
  <link name="link_5">
    <inertial>
      <origin xyz="-1e-06 0.020775 0.086205" rpy="0 0 0"/>
      <mass value="1.6006"/>
      <inertia ixx="0.0088081" iyy="0.0081352" izz="0.0035971" ixy="1.23e-07" ixz="-5.67e-08" iyz="-0.0026144"/>
    </inertial>
    <visual name="link_5_visual_0">
      <origin xyz="0 0 0.0085" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </visual>
    <visual name="link_5_visual_1">
      <origin xyz="0 0.04 0.1985" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </visual>
    <visual name="link_5_visual_2">
      <origin xyz="0 0.02 0.1035" rpy="-0.207 0 0"/>
      <geometry><cylinder radius="0.07" length="0.198"/></geometry>
    </visual>
    <collision name="link_5_collision_0">
      <origin xyz="0 0 0.0085" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision name="link_5_collision_1">
      <origin xyz="0 0.04 0.1985" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision name="link_5_collision_2">
      <origin xyz="0 0.02 0.1035" rpy="-0.207 0 0"/>
      <geometry><cylinder radius="0.07" length="0.198"/></geometry>
    </collision>
  </link>
  <link name="link_6">
    <inertial>
      <origin xyz="0 -0.004518 -0.002953" rpy="0 0 0"/>
      <mass value="1.493"/>
      <inertia ixx="0.0029854" iyy="0.0029983" izz="0.0032363" ixy="-3.98e-09" ixz="-1.72e-09" iyz="2.54e-05"/>
    </inertial>
    <visual name="link_6_visual_0">
      <origin xyz="0 -0.01 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
    </visual>
    <collision name="link_6_collision_0">
      <origin xyz="0 -0.01 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
    </collision>
  </link>
  <link name="link_7">
    <inertial>
      <origin xyz="0 0 -0.015815" rpy="0 0 0"/>
      <mass value="0.10869"/>
      <inertia ixx="4.179e-05" iyy="4.179e-05" izz="7.008e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual name="link_7_visual_0">
      <origin xyz="0 0 -0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.03"/></geometry>
    </visual>
    <visual name="link_7_visual_1">
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.012" length="0.06"/></geometry>
    </visual>
    <visual name="link_7_visual_2">
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </visual>
    <collision name="link_7_collision_0">
      <origin xyz="0 0 -0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.03"/></geometry>
    </collision>
    <collision name="link_7_collision_1">
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.012" length="0.06"/></geometry>
    </collision>
    <collision name="link_7_collision_2">
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <joint name="joint_1" type="revolute">
    <parent link="link_0"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.102" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" velocity="1.91986" effort="176"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0 0.2085" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0944" upper="2.0944" velocity="1.91986" effort="176"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0 0.1915" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" velocity="2.23402" effort="100"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0 0.2085" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0944" upper="2.0944" velocity="2.23402" effort="100"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 0 0.1915" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" velocity="3.56047" effort="100"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 0 0.1985" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0944" upper="2.0944" velocity="3.21141" effort="38"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="joint_7" type="revolute">
    <parent link="link_6"/>
    <child link="link_7"/>
    <origin xyz="0 0 0.078" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" velocity="3.21141" effort="38"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="tool_tip"/>
  <joint name="tool_tip_joint" type="fixed">
    <parent link="link_7"/>
    <child link="tool_tip"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
  </joint>
</robot>
