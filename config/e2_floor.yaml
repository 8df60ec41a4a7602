# Scenario E2, floor row of Table I: the E2 task (sinusoid tracking, see e2_obstacle.yaml) with the
# obstacle never moving (0.40 m beside the path centre): the torque rate the task alone needs.
# Layout and validation: smooth_constraint_control/contract/scenario.py.
name: e2_floor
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
