# Parameters of the sim_bridge node. The node's built-in defaults equal these values (a test checks
# it), so it starts with no arguments; pass this file to override:
#   ros2 run smooth_constraint_control sim_bridge --ros-args --params-file config/sim_bridge.yaml
# See docs/sim_bridge.md.
/**:
  ros__parameters:
    robot_description_file: ""         # URDF path; empty = the package's KUKA LWR 4+ (read-only)
    scenario_file: "e2_obstacle.yaml"  # scenario: a name in config/ or a path (read-only)
    mode: "lockstep"                   # lockstep | realtime (read-only)
    command_timeout: 0.5               # wall s without a valid command -> watchdog safe hold
    startup_timeout: 30.0              # wall s to wait for the peers before step 0 (lockstep: and the first command)
    real_time_factor: 1.0              # realtime mode (and lockstep on the safe hold): sim s per wall s
    joint_damping: 0.0                 # MuJoCo joint damping [N m s/rad] (read-only)
    joint_friction: 0.0                # MuJoCo joint frictionloss [N m] (read-only)
    hold_damping: 20.0                 # safe hold: tau = g(q) - hold_damping * M(q) qd [1/s]
    diagnostics_period: 0.1            # sim s between diagnostics messages
    duration: 0.0                      # run length [sim s] instead of the scenario's; 0 = the scenario's (read-only)
    wait_subscribers: [""]             # start gate: own topics' matched subscriber counts, 'topic=N' (read-only)
