# Scenario E2 of Table I, floor row: the task and geometry of e2_onto_tool.yaml with the obstacle
# never moving (0.35 m beyond the path centre): the torque rate the task alone needs.
# Layout and validation: smooth_constraint_control/contract/scenario.py.
name: e2_onto_tool_floor
duration: 8.0
# timing: the paper's (dt 1 ms, mpc_step T 10 ms, preview_horizon N_T 1.5 s), the defaults of
# contract/scenario.py; a scenario sets dt, mpc_step, preview_horizon only to differ
robot:
  task_frame: tool_tip         # the LWR's tool point (its URDF's tip)
  q0: [0.0, -0.6, 0.0, 1.5, 0.0, -1.0416, 0.0]
  qd0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
controller:                    # whole_body_controller parameters (as in e2_onto_tool.yaml)
  task_mode: motion
  sinusoid_centre: {relative_to: tool_tip, offset: [0.0, 0.0, 0.0]}
  sinusoid_axis: [0.0, 1.0, 0.0]
  sinusoid_amplitude: 0.15
  sinusoid_frequency: 0.2
  safety_distance: 0.03
smoother:                      # constraint_smoother parameters (as in e2_onto_tool.yaml)
  obstacle_sides: [-1, 1, 1]
world:
  obstacles:
    obstacle_1: {radius: 0.05}
schedules:
  obstacles:
    obstacle_1:
      - {t: 0.0, position: {relative_to: tool_tip, offset: [0.0, -0.35, 0.0]}}
