# Parameters of the constraint_smoother node. The node's built-in defaults equal these values (a test checks
# it), so it starts with no arguments; pass this file to override:
#   ros2 run smooth_constraint_control constraint_smoother --ros-args --params-file config/smoother.yaml
# See docs/smoother.md for the formulas (paper eq. 12-21) and the conservativeness argument.
/**:
  ros__parameters:
    robot_description_file: ""   # URDF path; empty = the package's KUKA LWR 4+
    method: "mpc"                # none | mpc (eq. 14 / 19) | mpc_dynamic (eq. 14 / 20-21)
    mpc_step: 0.01               # T [s]
    horizon: 1.5                 # N_T [s], N = N_T / T = 150
    alpha: 100000.0              # obstacle tracking weight (eq. 19); alpha/beta = 1e5 (paper)
    beta: 1.0                    # obstacle jerk weight (eq. 19)
    gamma: 0.1                   # force-limit rate weight [s^2] (eq. 14)
    lambda_: 0.01                # eq. 21 regulation term [m]
    force_bound_ids: ["contact_normal"]
    coupling_matrix: [0.0]       # rows of C (row-major), C f_bar <= 0, e.g. [1.0, 1.0, -1.0] = f1 + f2 <= f3
    coupling_shape: [1, 1]       # [rows, cols]; the 1x1 zero matrix = no coupling
    obstacle_ids: ["obstacle_1"]
    obstacle_radii: [0.05]       # [m], one per id
    obstacle_sides: [-1, -1, 1]  # robot side along x, y, z per id (per_axis formulation)
    obstacle_formulation: "per_axis"   # per_axis (eq. 19) | sphere (3-D, publishes smoothed radii)
    overshoot_cap: true          # per_axis: no overshoot past the raw preview toward the robot (false = eq. 19 alone)
    radius_rate_weight: 0.1      # sphere formulation: radius rate weight [s^2]
    margin: 0.0                  # extra tightening of the force bounds in the QP [N]
    free_running: false          # true: step on a sim-time timer every T from the latest previews
