# Parameters of the sim_bridge node, at their defaults. Generated from
# sim_bridge.config.SimBridgeConfig by `python -m smooth_constraint_control.system.param_docs`:
# edit the config class, not this file. Pass it (or a copy with your values) with
#   ros2 run smooth_constraint_control sim_bridge --ros-args --params-file config/<this file>
# See docs/parameters.md for ranges and docs/ for what each one does.
# Not here: robot_description_file, mesh_paths, locked_joints, task_frame, contact_frames, dt, mpc_step, preview_horizon: a scenario_file fills them; without one, give them with -p or a file of your own (their defaults: docs/parameters.md).
/**:
  ros__parameters:
    # scenario YAML the sim plays (a name in the package's config/ or a path); empty = none: the robot of these parameters alone, from initial_positions, until stopped
    scenario_file: ''
    # without a scenario_file: the start q0 [rad or m], URDF joint order; [0.0] = each joint at 0, moved into its limits
    initial_positions: [0.0]
    # lockstep (wait for each step's command) or realtime (1/dt Hz wall clock); one of lockstep, realtime
    mode: lockstep
    # wall seconds without a valid command before the watchdog's safe hold engages; [0.001, 60]; live
    command_timeout: 0.5
    # wall seconds to wait for the peers before step 0 (and, lockstep, for the first command), saying what it waits for; 0 = as long as it takes; [0, 3600]
    startup_timeout: 0.0
    # realtime mode (and lockstep on the safe hold): sim seconds per wall second; [0.01, 100]; live
    real_time_factor: 1.0
    # realtime mode: SCHED_FIFO priority (1-99) of the thread of the sim's loop while it runs (in a container also the callbacks it executes), as ros2_control's controller_manager thread_priority; not permitted (no CAP_SYS_NICE or rtprio limit) or one CPU only: a warning and the default scheduler; 0 = the default scheduler; [0, 99]
    thread_priority: 50
    # realtime mode, with thread_priority applied: SCHED_FIFO priority (1-99) of the process's middleware threads (those Python did not start: Fast DDS's reception, event and discovery threads) while the loop runs; they deliver the commands the loop takes and hold the locks its publishes need; 0 = left alone; [0, 99]
    middleware_priority: 49
    # realtime mode: the CPU wake-up latency [us] requested from the kernel's PM QoS (/dev/cpu_dma_latency, as cyclictest does) while the loop runs; 0 = idle CPUs poll instead of halting, so the loop's wake-up never waits for a halted (virtual) CPU; -1 = no request; not permitted (not root): a warning; [-1, 2e+09]
    cpu_dma_latency: 0
    # viscous damping of every joint in MuJoCo [N m s/rad]; [0, 100]
    joint_damping: 0.0
    # Coulomb friction (frictionloss) of every joint in MuJoCo [N m]; [0, 100]
    joint_friction: 0.0
    # safe hold damping rate D_h [1/s]: tau = g(q) - D_h M(q) qd; needs D_h dt < 1; [0, 10000]; live
    hold_damping: 20.0
    # sim seconds between diagnostics messages; [0.001, 10]; live
    diagnostics_period: 0.1
    # rate [Hz of sim time] of /robot_markers, the links' collision shapes at their poses for viewers (Foxglove, RViz); 0 = not published; [0, 1000]
    markers_rate: 30.0
    # open MuJoCo's passive viewer on a copy of the simulated world (a window; the launcher's --view); no display, or one that cannot be opened: a warning and no window
    viewer: false
    # run length [sim s] instead of the scenario's; 0 = the scenario's (without one: until stopped); [0, 1e+06]
    duration: 0.0
    # realtime mode: a step without a new command applies the last one again, for at most this many steps in a row (a command that came late); then the safe hold until one comes (a controller that lost its CPU: an old torque is not driven on into what moved since); counted as reused_steps / expired_steps, logged; [0, 100000]; live
    command_reuse_steps: 5
    # take commands without the joints@<stamp> label (a ros2_control-style forward command client); false: refused and counted, so no other participant drives the arm; live
    accept_unlabelled_commands: false
    # a joint faster than this fraction of its URDF velocity limit puts the arm on the safe hold until every joint is below it again (the robot's own safety controller; counted, ERROR); 0 = off; [0, 10]; live
    velocity_guard: 1.2
    # before step 0 wait until, for each entry 'topic=N', the topic has N matched subscriptions (publishers for the command topic), or for 'topic=node+node' these nodes' endpoints are in the graph and every one there is matched (system.description writes it); not met within startup_timeout: exit 1. [''] = the default peers (a command publisher, /joint_states and preview subscribers), started without after startup_timeout
    start_gate: ['']
