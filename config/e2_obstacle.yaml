# Scenario E2 (paper §IV.B, Table I): tool_tip tracks x_ref(t) = c + A sin(2 pi f t) e_y with
# c = tool_tip at q0, A = 0.15 m, f = 0.25 Hz, orientation held (tool down). The sphere
# "obstacle_1" (r = 0.05 m) sits 0.40 m beside the path centre, jumps onto the path (0.05 m) at
# 3.8 s and back at 5.8 s. Layout and validation: smooth_constraint_control/contract/scenario.py.
name: e2_obstacle
duration: 8.0
dt: 0.001
mpc_step: 0.01
preview_horizon: 1.5
robot:
  q0: [0.0, -0.6, 0.0, 1.5, 0.0, -1.0416, 0.0]
  qd0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
controller:                    # whole_body_controller parameter overrides (names of its PARAMS; its defaults are this task)
  task_mode: motion
  sinusoid_centre: {relative_to: tool_tip, offset: [0.0, 0.0, 0.0]}
  sinusoid_axis: [0.0, 1.0, 0.0]
  sinusoid_amplitude: 0.15
  sinusoid_frequency: 0.25
  obstacle_ids: [obstacle_1]
  obstacle_radii: [0.05]
smoother:                      # constraint_smoother parameter overrides
  obstacle_ids: [obstacle_1]
  obstacle_radii: [0.05]
  force_bound_ids: [""]        # no force limit in E2 ([""] = none)
world:
  obstacles:
    obstacle_1: {radius: 0.05}
schedules:
  obstacles:
    obstacle_1:
      - {t: 0.0, position: {relative_to: tool_tip, offset: [0.0, 0.40, 0.0]}}
      - {t: 3.8, position: {relative_to: tool_tip, offset: [0.0, 0.05, 0.0]}}
      - {t: 5.8, position: {relative_to: tool_tip, offset: [0.0, 0.40, 0.0]}}
