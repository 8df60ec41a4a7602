# The floor row of e2_panda.yaml: the same task and robot, the sphere never moves (it stays where
# it waits): the torque rate the task alone needs.
name: e2_panda_floor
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
