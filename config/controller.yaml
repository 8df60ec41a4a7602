# Parameters of the whole_body_controller node, at their defaults. Generated from
# whole_body_controller.config.ControllerConfig by `python -m smooth_constraint_control.system.param_docs`:
# edit the config class, not this file. Pass it (or a copy with your values) with
#   ros2 run smooth_constraint_control whole_body_controller --ros-args --params-file config/<this file>
# See docs/parameters.md for ranges and docs/ for what each one does.
# Not here: robot_description_file, mesh_paths, locked_joints, task_frame, contact_frames, dt, obstacle_ids, obstacle_radii, mpc_step: a scenario_file fills them; without one, give them with -p or a file of your own (their defaults: docs/parameters.md).
/**:
  ros__parameters:
    # scenario whose robot, timing, obstacles and force bounds the controller takes (a name in config/ or a path); empty = none: they are this node's own parameters
    scenario_file: ''
    # 'motion' (E2: the frame tracks the sinusoid) or 'force' (E1: push with force_reference along the contact normal, hold the tangential position); one of motion, force
    task_mode: motion
    # constraint time step δt_c of eq. 4-5 [s] (> dt, §III.C); [1e-05, 10]; live
    joint_limit_dt: 0.1
    # constraint time step δt_c of eq. 8 [s] (> dt, §III.C); [1e-05, 10]; live
    obstacle_dt: 0.05
    # margin inside the URDF position limits [rad]; [0, 1]
    joint_limit_margin: 0.04
    # K_p of the position task [1/s²]; [0, 1e+06]; live
    kp_position: 400.0
    # K_d of the position task [1/s]; [0, 10000]; live
    kd_position: 40.0
    # saturation of the position error in the PD [m] (0 = none): after a long blocked stretch the task comes back at K_p e_max, not at K_p e; [0, 1]; live
    max_position_error: 0.02
    # K_p of the orientation task [1/s²]; [0, 1e+06]; live
    kp_orientation: 400.0
    # K_d of the orientation task [1/s]; [0, 10000]; live
    kd_orientation: 40.0
    # Q: weight of the position task (eq. 10); [0, 1e+06]; live
    weight_position: 1.0
    # Q: weight of the orientation task (eq. 10); [0, 1e+06]; live
    weight_orientation: 1.0
    # Q: weight of the contact force task (eq. 10); [0, 1e+06]; live
    weight_force: 1.0
    # K_p of the posture task [1/s²]; [0, 1e+06]; live
    posture_kp: 10.0
    # K_d of the posture task [1/s]; [0, 10000]; live
    posture_kd: 6.0
    # weight of the posture task; [0, 1000]; live
    posture_weight: 0.001
    # W of the min-jerk term W‖q̈ - q̈_prev‖² (§IV.A); [0, 1000]; live
    min_jerk_weight: 0.001
    # R of ‖χ‖²_R (eq. 10); > 0 makes the QP strictly convex; [1e-15, 1]; live
    regularization: 1.0e-06
    # centre c of the E2 sinusoid [m], 3 values; [0.0] = the task frame position at the first state
    sinusoid_centre: [0.0]
    # amplitude A of the E2 sinusoid [m]; [0, 0.5]; live
    sinusoid_amplitude: 0.15
    # frequency f of the E2 sinusoid [Hz]; [0, 5]; live
    sinusoid_frequency: 0.25
    # direction e of the E2 sinusoid (world); [-1000, 1000]
    sinusoid_axis: [0.0, 1.0, 0.0]
    # F_ref [N]: normal contact force on the robot in force mode; [0, 500]; live
    force_reference: 20.0
    # outward surface normal n per contact (world), 3 values per contact frame; [-1000, 1000]
    contact_normals: [0.0, 0.0, 1.0]
    # smoothed force-limit id bounding each contact's normal force (eq. 9/12)
    force_bound_ids: [contact_normal]
    # rigid-contact directions: 'normal' (frictionless) or 'all'; one of normal, all
    contact_directions: normal
    # coupled bound C (rows × contacts, flattened), Σ_i C_ri f_i ≤ f̄_r; [0.0] = none; [-1e+06, 1e+06]
    coupled_bound_matrix: [0.0]
    # bound id of each coupled row; [''] = none
    coupled_bound_ids: ['']
    # d_safe of eq. 8 [m]; [0, 0.5]; live
    safety_distance: 0.01
    # broadphase: pairs farther than this are not computed (inactive rows) [m]; [0, 10]
    obstacle_activation_distance: 0.2
    # weight of the slack in the relaxed QP (fallback 1); [1e-06, 1e+12]; live
    slack_weight: 1000000.0
    # D of the safe command g(q) - D q̇ [N m s/rad]; [0, 100]; live
    safe_damping: 5.0
    # torque-rate limit of the safe command [N m/s]; [1e-06, 100000]; live
    safe_torque_rate: 1000.0
    # QP solver of the tick: daqp (dual active set, exact) or osqp (ADMM, warm-started); docs/bench.md; one of daqp, osqp
    qp_solver: daqp
    # OSQP absolute tolerance (qp_solver osqp); [1e-12, 1]
    eps_abs: 1.0e-06
    # OSQP relative tolerance (qp_solver osqp); [0, 1]
    eps_rel: 1.0e-06
    # OSQP maximum iterations (qp_solver osqp); [1, 1e+06]
    max_iter: 4000
    # OSQP solution polishing (exact active-set solution; qp_solver osqp)
    polishing: true
    # wait for the smoothed bounds of the current MPC step before answering a state (docs/lockstep_protocol.md); false: answer at once, only the first state waiting for the first bounds
    lockstep: true
    # real time (lockstep false): SCHED_FIFO priority (1-99) of the node's thread and its middleware threads while it spins, between the sim's (50, 49) and the smoother's (1): every state is answered within its period while other work shares the cores; not permitted or one CPU only: a warning and the default scheduler; 0 = the default scheduler; [0, 99]
    thread_priority: 40
    # real time (lockstep false): a state answered more than half a step after its stamp (by the node's clock) is advanced by its age, at most this long, under the last commanded q̈ before the tick: the constraints hold where the arm is when the command applies [s]; 0 = answer it as it was; [0, 0.1]; live
    late_state_horizon: 0.005
    # in lockstep also wait for /constraints/smoothed_obstacle_radii (automatic once one was received)
    lockstep_wait_radii: false
    # before the first command wait (at most 5 s) until, for each entry 'topic=node+node' of its command or diagnostics topic, these nodes' subscriptions are in the graph and every one there is matched (system.description writes it); [''] = every subscription the graph shows, at most 2 s
    start_gate: ['']
    # wall time to wait for smoothed bounds before answering with what is held [s]; [0.001, 60]; live
    lockstep_timeout: 0.5
    # smoothed bounds older than this (sim time) are stale [s]; [0.0001, 10]; live
    bound_timeout: 0.1
    # smoothed stamps later than the state by more are refused [s] (one MPC step: a message stamped ahead never blocks the next on-time one); [0, 10]; live
    future_tolerance: 0.01
    # a /joint_states velocity beyond (1 + this) x its URDF limit is not believed: safe command and ERROR; [0, 100]; live
    state_velocity_margin: 0.5
    # a /joint_states position beyond its URDF limits by more than this is not believed [rad]; [0, 10]; live
    state_position_margin: 0.2
    # radius inflation of a stale obstacle [m]; [0, 1]; live
    stale_inflation: 0.05
    # publish diagnostics every N ticks (and on new issues); [1, 100000]; live
    diagnostics_every: 10
    # minimum wall time between two logs of the same kind [s]; [0, 3600]; live
    log_throttle: 1.0
