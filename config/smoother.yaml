# Parameters of the constraint_smoother node, at their defaults. Generated from
# constraint_smoother.config.SmootherConfig by `python -m smooth_constraint_control.system.param_docs`:
# edit the config class, not this file. Pass it (or a copy with your values) with
#   ros2 run smooth_constraint_control constraint_smoother --ros-args --params-file config/<this file>
# See docs/parameters.md for ranges and docs/ for what each one does.
# Not here: mpc_step, preview_horizon, force_bound_ids, obstacle_ids, obstacle_radii: a scenario_file fills them; without one, give them with -p or a file of your own (their defaults: docs/parameters.md).
/**:
  ros__parameters:
    # scenario whose timing, obstacles and force bounds the smoother takes (a name in config/ or a path); empty = none: they are this node's own parameters
    scenario_file: ''
    # smoothing method: none (the raw bound, the baseline), mpc (eq. 14 / 19), mpc_dynamic (eq. 14 / 20-21) or an alternative; one of none, mpc, mpc_dynamic, linear_ramp, quintic, ruckig, lowpass; live
    method: mpc
    # obstacle tracking weight alpha (eq. 19); [1e-12, 1e+12]; live
    alpha: 100000.0
    # obstacle jerk weight beta (eq. 19); [1e-12, 1e+12]; live
    beta: 1.0
    # force-limit rate weight gamma [s^2] (eq. 14); [1e-12, 1e+12]; live
    gamma: 0.1
    # regulation term lambda of the dynamic weights (eq. 21) [m]; [1e-12, 1000]; live
    lambda_: 0.01
    # coupling rows C (flattened, row-major): C f_bar <= 0; all-zero rows are ignored; [-1e+06, 1e+06]; live
    coupling_matrix: [0.0]
    # shape [rows, cols] of coupling_matrix; cols = number of force ids; [0, 1000]; live
    coupling_shape: [1, 1]
    # the robot's side (-1/+1) along x, y, z (per_axis formulation, eq. 19): 3 values for every obstacle, or 3 per obstacle id; [-1, 1]; live
    obstacle_sides: [-1, -1, 1]
    # per_axis (paper eq. 19) or sphere (3-D, publishes radii); one of per_axis, sphere; live
    obstacle_formulation: per_axis
    # per_axis formulation: cap the smoothed centre at the most robot-side raw centre of the preview (no overshoot toward the robot; false = the paper's eq. 19 alone); live
    overshoot_cap: true
    # sphere formulation: weight of the radius rate [s^2]; [1e-12, 1e+12]; live
    radius_rate_weight: 0.1
    # extra tightening of the force bounds in the QP [N] (the committed step is made exact anyway); [0, 0.01]; live
    margin: 0.0
    # form of the force-limit MPC: banded (box QP, banded active set), sparse or condensed (OSQP); benchmarks/smoother_tick.py; one of banded, sparse, condensed; live
    force_form: banded
    # QP solver of the per-axis obstacle MPC (solvers/obstacle_qp.py); one of banded, daqp, osqp_sparse, osqp_condensed; live
    obstacle_solver: banded
    # step on a sim-time timer every T instead of once per preview (real-time mode)
    free_running: false
    # free_running: SCHED_FIFO priority (1-99) of the node's thread and its middleware threads while it spins, below the sim's (50, 49): its MPC steps are not held back by the controller's and the recorder's processes on a shared core; not permitted or one CPU only: a warning and the default scheduler; 0 = the default scheduler; [0, 99]
    thread_priority: 1
    # a preview stamped later than sim time by more is refused [s] (one MPC step: in lockstep /clock and the preview of a step may arrive in either order); [0, 1]; live
    future_tolerance: 0.01
    # free_running: a preview stamped ahead of sim time by more than future_tolerance but at most this is held and taken when sim time reaches it, farther ahead refused [s] (the node's /clock can lag the sim's previews after a stretch without a CPU); [0, 1]; live
    future_hold: 0.1
    # a preview with more points is refused (each breakpoint is a point; the scenarios send 1-4); [1, 1e+06]; live
    max_preview_points: 1000
    # a preview message larger than this is refused before it is decoded [bytes]; [1000, 1e+09]; live
    max_preview_bytes: 1000000
    # a force-limit preview with a value above this is refused [N]; [0, 1e+09]; live
    max_force_limit: 10000.0
    # an obstacle preview with a centre farther from the robot's base is refused [m]; [0, 1e+06]; live
    max_obstacle_distance: 100.0
    # publish /constraint_smoother/diagnostics every N MPC steps (and on each refusal or event); [1, 100000]; live
    diagnostics_every: 10
    # before the first answer wait (at most 5 s) until, for each entry 'topic=node+node' of a smoothed topic, these nodes' subscriptions are in the graph and every one there is matched (system.description writes it); [''] = every subscription the graph shows, at most 2 s
    start_gate: ['']
