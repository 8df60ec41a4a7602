# Scenario E2, floor row of Table I: the E2 task (sinusoid tracking, see e2_obstacle.yaml) with the
# obstacle never moving (0.40 m beside the path centre): the torque rate the task alone needs.
# Layout and validation: smooth_constraint_control/contract/scenario.py.
name: e2_floor
duration: 8.0
# timing: the paper's (dt 1 ms, mpc_step T 10 ms, preview_horizon N_T 1.5 s), the defaults of
# contract/scenario.py; a scenario sets dt, mpc_step, preview_horizon only to differ
robot:
  task_frame: tool_tip         # the LWR's tool point (its URDF's tip)
  q0: [0.0, -0.6, 0.0, 1.5, 0.0, -1.0416, 0.0]
  qd0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
# The obstacle "obstacle_1" (world.obstacles) and the timing are the scenario's: every node takes
# them from this file. The section below sets the E2 task (docs/parameters.md); the launcher
# passes it as ROS parameters.
controller:                    # whole_body_controller parameters
  task_mode: motion
  sinusoid_centre: {relative_to: tool_tip, offset: [0.0, 0.0, 0.0]}
  sinusoid_axis: [0.0, 1.0, 0.0]
  sinusoid_amplitude: 0.15
  sinusoid_frequency: 0.25
world:
  obstacles:
    obstacle_1: {radius: 0.05}
schedules:
  obstacles:
    obstacle_1:
      - {t: 0.0, position: {relative_to: tool_tip, offset: [0.0, 0.40, 0.0]}}
