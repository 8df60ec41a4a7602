# Scenario E1 (paper §IV.A, Fig. 9-10): push on a fixed rigid box with F_ref = 20 N along its normal
# while holding the tangential position and the orientation (tool down); the contact force limit
# "contact_normal" drops discontinuously: 50 N, 12 N from 5 s, 16 N from 6 s, 0 N from 9 s.
# Layout and validation: smooth_constraint_control/contract/scenario.py. Positions written
# {relative_to: tool_tip, offset: [...]} are the tool_tip position at q0 (Pinocchio) + offset.
name: e1_force
duration: 11.0
# timing: the paper's (dt 1 ms, mpc_step T 10 ms, preview_horizon N_T 1.5 s), the defaults of
# contract/scenario.py; a scenario sets dt, mpc_step, preview_horizon only to differ
robot:
  task_frame: tool_tip         # the LWR's tool point (its URDF's tip)
  contact_frames: [tool_tip]   # pushes on the box
  q0: [0.0, -0.6, 0.0, 1.5, 0.0, -1.0416, 0.0]
  qd0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
# The obstacles (none here), the force bound "contact_normal" and the timing are the scenario's:
# every node takes them from this file. The sections below set only what differs from a node's
# defaults (docs/parameters.md); the launcher passes them as ROS parameters.
controller:                    # whole_body_controller parameters
  task_mode: force             # push with force_reference along the contact normal, hold tangential position and orientation
  force_reference: 20.0        # n^T F_c on the robot [N]
  contact_normals: [0.0, 0.0, 1.0]   # the box's top-face normal (world)
  force_bound_ids: [contact_normal]
  min_jerk_weight: 0.001       # baseline W of W||qdd - qdd_prev||^2 (paper §IV.A)
  regularization: 1.0e-06      # R
  weight_force: 1.0            # Q = I
world:
  box:                         # tip just touching at t = 0: top face at the tool_tip height, centred under it
    top_center: {relative_to: tool_tip, offset: [0.0, 0.0, 0.0]}
    half_size: [0.15, 0.15, 0.05]
    quat: [1.0, 0.0, 0.0, 0.0]   # top-face normal = +z (world)
schedules:
  force_limits:
    contact_normal:
      - {t: 0.0, value: 50.0}
      - {t: 5.0, value: 12.0}
      - {t: 6.0, value: 16.0}
      - {t: 9.0, value: 0.0}
