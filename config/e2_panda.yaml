# Table I's E2 (e2_onto_tool.yaml) on the Franka Emika Panda of example-robot-data, from its stock
# URDF (meshes found in the example-robot-data install, the fingers locked closed): the hand's TCP
# tracks x_ref(t) = c + A sin(2 pi f t) e_y with c = the TCP at q0, A = 0.15 m, f = 0.2 Hz,
# orientation held. The sphere "obstacle_1" (r = 0.05 m) waits 0.35 m beyond the path centre on
# the -y side; at 3.8 s it jumps 0.06 m towards the robot, onto the hand (wider than the LWR's
# probe: it lands 9.4 mm from it, inside the 30 mm safety distance); at 5.8 s it leaves.
name: e2_panda
duration: 8.0
robot:
  description: example-robot-data:panda
  locked_joints: {panda_finger_joint1: 0.0, panda_finger_joint2: 0.0}
  task_frame: panda_hand_tcp
  q0: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
controller:
  task_mode: motion
  sinusoid_centre: {relative_to: panda_hand_tcp, offset: [0.0, 0.0, 0.0]}
  sinusoid_axis: [0.0, 1.0, 0.0]
  sinusoid_amplitude: 0.15
  sinusoid_frequency: 0.2
  safety_distance: 0.03
smoother:
  obstacle_sides: [-1, 1, 1]
world:
  obstacles:
    obstacle_1: {radius: 0.05}
schedules:
  obstacles:
    obstacle_1:
      - {t: 0.0, position: {relative_to: panda_hand_tcp, offset: [0.0, -0.35, 0.0]}}
      - {t: 3.8, position: {relative_to: panda_hand_tcp, offset: [0.0, -0.29, 0.0]}}
      - {t: 5.8, position: {relative_to: panda_hand_tcp, offset: [0.0, -0.35, 0.0]}}
