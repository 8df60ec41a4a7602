# Parameters of the whole_body_controller node (defaults = the E2 obstacle task). The node's
# built-in defaults equal these values (test/test_config_defaults.py checks it), so it starts with
# no arguments; pass this file (or a scenario's overrides) to change them:
#   ros2 run smooth_constraint_control whole_body_controller --ros-args --params-file config/controller.yaml
# See docs/controller.md for what each one does.
/**:
  ros__parameters:
    robot_description_file: ""  # URDF path; empty = the package's KUKA LWR 4+
    task_mode: "motion"  # 'motion' (E2: frame tracks the sinusoid) or 'force' (E1: push with force_reference alon...
    task_frame: "tool_tip"  # frame of the position/orientation task
    dt: 0.001  # control step [s]
    joint_limit_dt: 0.1  # constraint time step δt_c of eq. 4-5 [s] (> dt, §III.C)
    obstacle_dt: 0.05  # constraint time step δt_c of eq. 8 [s] (> dt, §III.C)
    joint_limit_margin: 0.04  # margin inside the URDF position limits [rad]
    kp_position: 400.0  # K_p of the position task [1/s²]
    kd_position: 40.0  # K_d of the position task [1/s]
    max_position_error: 0.02  # saturation of the position error in the PD [m] (0 = none): after a long blocked stretch the task comes back at K_p e_max, not at K_p e
    kp_orientation: 400.0  # K_p of the orientation task [1/s²]
    kd_orientation: 40.0  # K_d of the orientation task [1/s]
    weight_position: 1.0  # Q: weight of the position task (eq. 10)
    weight_orientation: 1.0  # Q: weight of the orientation task (eq. 10)
    weight_force: 1.0  # Q: weight of the contact force task (eq. 10)
    posture_kp: 10.0  # K_p of the posture task [1/s²]
    posture_kd: 6.0  # K_d of the posture task [1/s]
    posture_weight: 0.001  # weight of the posture task
    min_jerk_weight: 0.001  # W of the min-jerk term W‖q̈ - q̈_prev‖² (§IV.A)
    regularization: 1.0e-06  # R of ‖χ‖²_R (eq. 10)
    sinusoid_centre: [0.0]  # centre c of the E2 sinusoid [m], 3 values; [0.0] (one value) = the task frame position ...
    sinusoid_amplitude: 0.15  # amplitude A of the E2 sinusoid [m]
    sinusoid_frequency: 0.25  # frequency f of the E2 sinusoid [Hz]
    sinusoid_axis: [0.0, 1.0, 0.0]  # direction e of the E2 sinusoid (world)
    force_reference: 20.0  # F_ref [N]: normal contact force on the robot in force mode
    contact_frames: ["tool_tip"]  # contact frames (one 3-D force each)
    contact_normals: [0.0, 0.0, 1.0]  # outward surface normal n per contact (world), 3 values per contact frame
    force_bound_ids: ["contact_normal"]  # smoothed force-limit id bounding each contact's normal force (eq. 9/12)
    contact_directions: "normal"  # rigid-contact directions: 'normal' (frictionless) or 'all'
    coupled_bound_matrix: [0.0]  # coupled bound C (rows × contacts, flattened), Σ_i C_ri f_i ≤ f̄_r; [0.0] with no couple...
    coupled_bound_ids: [""]  # bound id of each coupled row; [''] = none
    obstacle_ids: ["obstacle_1"]  # sphere obstacle ids; [""] = none (E1)
    obstacle_radii: [0.05]  # raw radius of each obstacle id [m]
    safety_distance: 0.01  # d_safe of eq. 8 [m]
    obstacle_activation_distance: 0.2  # broadphase: pairs farther than this are not computed (inactive rows) [m]
    slack_weight: 1000000.0  # weight of the slack in the relaxed QP (fallback 1)
    safe_damping: 5.0  # D of the safe command g(q) - D q̇ [N m s/rad]
    safe_torque_rate: 1000.0  # torque-rate limit of the safe command [N m/s]
    qp_solver: "daqp"  # QP solver of the tick: daqp (dual active set, exact) or osqp (ADMM, warm-started); docs/bench.md
    eps_abs: 1.0e-06  # OSQP absolute tolerance (qp_solver osqp)
    eps_rel: 1.0e-06  # OSQP relative tolerance (qp_solver osqp)
    max_iter: 4000  # OSQP maximum iterations (qp_solver osqp)
    polishing: true  # OSQP solution polishing (exact active-set solution; qp_solver osqp)
    lockstep: true  # wait for the smoothed bounds of the current MPC step before answering
    lockstep_wait_radii: false  # in lockstep also wait for /constraints/smoothed_obstacle_radii (automatic once one was ...
    mpc_step: 0.01  # MPC step T of the smoother [s] (lockstep)
    lockstep_timeout: 0.5  # wall time to wait for smoothed bounds before answering with what is held [s]
    bound_timeout: 0.1  # smoothed bounds older than this (sim time) are stale [s]
    future_tolerance: 0.05  # smoothed stamps later than the state by more are refused [s]
    stale_inflation: 0.05  # radius inflation of a stale obstacle [m]
    diagnostics_every: 10  # publish diagnostics every N ticks (and on new issues)
    log_throttle: 1.0  # minimum wall time between two logs of the same kind [s]
