# Scenario E2 of Table I (paper §IV.B): tool_tip tracks x_ref(t) = c + A sin(2 pi f t) e_y with
# c = tool_tip at q0, A = 0.15 m, f = 0.2 Hz (the tool turns at y = -A at 3.75 s), orientation
# held (tool down). The sphere "obstacle_1" (r = 0.05 m) waits 0.35 m beyond the path centre on
# the -y side; at 3.8 s it jumps 0.125 m towards the robot, onto the tool: it lands 7.9 mm from
# the robot, inside the 30 mm safety distance, so the avoidance row binds at once and the
# tracking stops (the tool is held off its turn) until the reference turns back; at 5.8 s it
# leaves. docs/study.md: why this geometry, and how Table I moves with it.
# Layout and validation: smooth_constraint_control/contract/scenario.py.
name: e2_onto_tool
duration: 8.0
# timing: the paper's (dt 1 ms, mpc_step T 10 ms, preview_horizon N_T 1.5 s), the defaults of
# contract/scenario.py; a scenario sets dt, mpc_step, preview_horizon only to differ
robot:
  task_frame: tool_tip         # the LWR's tool point (its URDF's tip)
  q0: [0.0, -0.6, 0.0, 1.5, 0.0, -1.0416, 0.0]
  qd0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
# The obstacle "obstacle_1" (world.obstacles) and the timing are the scenario's: every node takes
# them from this file. The sections below set the E2 task and geometry (docs/parameters.md); the
# launcher passes them as ROS parameters, the same in every row.
controller:                    # whole_body_controller parameters
  task_mode: motion
  sinusoid_centre: {relative_to: tool_tip, offset: [0.0, 0.0, 0.0]}
  sinusoid_axis: [0.0, 1.0, 0.0]
  sinusoid_amplitude: 0.15
  sinusoid_frequency: 0.2
  safety_distance: 0.03        # d_safe of eq. 8 [m]
smoother:                      # constraint_smoother parameters
  obstacle_sides: [-1, 1, 1]   # the robot is on the +y side of the sphere (eq. 19's one side)
world:
  obstacles:
    obstacle_1: {radius: 0.05}
schedules:
  obstacles:
    obstacle_1:
      - {t: 0.0, position: {relative_to: tool_tip, offset: [0.0, -0.35, 0.0]}}
      - {t: 3.8, position: {relative_to: tool_tip, offset: [0.0, -0.225, 0.0]}}
      - {t: 5.8, position: {relative_to: tool_tip, offset: [0.0, -0.35, 0.0]}}
