"""Every parameter of the whole_body_controller, declared once (``contract.parameters``).

The node's ROS parameters, ``config/controller.yaml`` and ``docs/parameters.md`` derive from
:class:`ControllerConfig`. The control step ``dt``, the MPC step ``mpc_step`` and the obstacles
(``obstacle_ids``, ``obstacle_radii``) are the scenario's (``scenario_file``). ``live`` ones may be
changed on a running node (``ros2 param set``); a change is checked exactly as at start-up and
applied by :meth:`~.controller.WholeBodyController.reconfigure`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smooth_constraint_control.contract.errors import ConfigError, require
from smooth_constraint_control.contract.parameters import parameter
from smooth_constraint_control.contract.robot_config import RobotParameters
from smooth_constraint_control.contract.scenario import DT, MPC_STEP
from smooth_constraint_control.contract.topics import START_GATE_TEXT, StartGateConfig

from .constraints.joint_position_limit import margin_problem

TASK_MODES = ("motion", "force")
QP_SOLVERS = ("daqp", "osqp")


@dataclass(frozen=True)
class ControllerConfig(StartGateConfig, RobotParameters):
    """The whole_body_controller's parameters (QP of eq. 10, its inputs and the node's timing;
    the robot's, RobotParameters, first)."""

    scenario_file: str = parameter("", "scenario whose robot, timing, obstacles and force bounds "
                                   "the controller takes (a name in config/ or a path); empty = "
                                   "none: they are this node's own parameters")
    task_mode: str = parameter("motion", "'motion' (E2: the frame tracks the sinusoid) or 'force' "
                               "(E1: push with force_reference along the contact normal, hold the "
                               "tangential position)", choices=TASK_MODES)
    dt: float = parameter(DT, "control step [s]", min=1e-5, max=1.0, scenario="dt")
    joint_limit_dt: float = parameter(0.1, "constraint time step δt_c of eq. 4-5 [s] (> dt, "
                                      "§III.C)", min=1e-5, max=10.0, live=True)
    obstacle_dt: float = parameter(0.05, "constraint time step δt_c of eq. 8 [s] (> dt, §III.C)",
                                   min=1e-5, max=10.0, live=True)
    joint_limit_margin: float = parameter(0.04, "margin inside the URDF position limits [rad]",
                                          min=0.0, max=1.0)
    kp_position: float = parameter(400.0, "K_p of the position task [1/s²]", min=0.0, max=1e6,
                                   live=True)
    kd_position: float = parameter(40.0, "K_d of the position task [1/s]", min=0.0, max=1e4,
                                   live=True)
    max_position_error: float = parameter(0.02, "saturation of the position error in the PD [m] "
                                          "(0 = none): after a long blocked stretch the task "
                                          "comes back at K_p e_max, not at K_p e", min=0.0,
                                          max=1.0, live=True)
    kp_orientation: float = parameter(400.0, "K_p of the orientation task [1/s²]", min=0.0,
                                      max=1e6, live=True)
    kd_orientation: float = parameter(40.0, "K_d of the orientation task [1/s]", min=0.0, max=1e4,
                                      live=True)
    weight_position: float = parameter(1.0, "Q: weight of the position task (eq. 10)", min=0.0,
                                       max=1e6, live=True)
    weight_orientation: float = parameter(1.0, "Q: weight of the orientation task (eq. 10)",
                                          min=0.0, max=1e6, live=True)
    weight_force: float = parameter(1.0, "Q: weight of the contact force task (eq. 10)", min=0.0,
                                    max=1e6, live=True)
    posture_kp: float = parameter(10.0, "K_p of the posture task [1/s²]", min=0.0, max=1e6,
                                  live=True)
    posture_kd: float = parameter(6.0, "K_d of the posture task [1/s]", min=0.0, max=1e4,
                                  live=True)
    posture_weight: float = parameter(0.001, "weight of the posture task", min=0.0, max=1e3,
                                      live=True)
    min_jerk_weight: float = parameter(0.001, "W of the min-jerk term W‖q̈ - q̈_prev‖² (§IV.A)",
                                       min=0.0, max=1e3, live=True)
    regularization: float = parameter(1e-06, "R of ‖χ‖²_R (eq. 10); > 0 makes the QP strictly "
                                      "convex", min=1e-15, max=1.0, live=True)
    sinusoid_centre: tuple = parameter([0.0], "centre c of the E2 sinusoid [m], 3 values; [0.0] "
                                       "= the task frame position at the first state", none=True)
    sinusoid_amplitude: float = parameter(0.15, "amplitude A of the E2 sinusoid [m]", min=0.0,
                                          max=0.5, live=True)
    sinusoid_frequency: float = parameter(0.25, "frequency f of the E2 sinusoid [Hz]", min=0.0,
                                          max=5.0, live=True)
    sinusoid_axis: tuple = parameter([0.0, 1.0, 0.0], "direction e of the E2 sinusoid (world)",
                                     min=-1e3, max=1e3)
    force_reference: float = parameter(20.0, "F_ref [N]: normal contact force on the robot in "
                                       "force mode", min=0.0, max=500.0, live=True)
    contact_normals: tuple = parameter([0.0, 0.0, 1.0], "outward surface normal n per contact "
                                       "(world), 3 values per contact frame", min=-1e3, max=1e3)
    force_bound_ids: tuple = parameter(["contact_normal"], "smoothed force-limit id bounding each "
                                       "contact's normal force (eq. 9/12)")
    contact_directions: str = parameter("normal", "rigid-contact directions: 'normal' "
                                        "(frictionless) or 'all'", choices=("normal", "all"))
    coupled_bound_matrix: tuple = parameter([0.0], "coupled bound C (rows × contacts, flattened), "
                                            "Σ_i C_ri f_i ≤ f̄_r; [0.0] = none", none=True,
                                            min=-1e6, max=1e6)
    coupled_bound_ids: tuple = parameter([""], "bound id of each coupled row; [''] = none",
                                         none=True)
    obstacle_ids: tuple = parameter([""], "sphere obstacle ids; [''] = none", none=True,
                                    scenario="obstacle_ids")
    obstacle_radii: tuple = parameter([0.0], "raw radius of each obstacle id [m]", none=True,
                                      min=0.0, max=10.0, scenario="obstacle_radii")
    safety_distance: float = parameter(0.01, "d_safe of eq. 8 [m]", min=0.0, max=0.5, live=True)
    obstacle_activation_distance: float = parameter(0.2, "broadphase: pairs farther than this "
                                                    "are not computed (inactive rows) [m]",
                                                    min=0.0, max=10.0)
    slack_weight: float = parameter(1e6, "weight of the slack in the relaxed QP (fallback 1)",
                                    min=1e-6, max=1e12, live=True)
    safe_damping: float = parameter(5.0, "D of the safe command g(q) - D q̇ [N m s/rad]", min=0.0,
                                    max=100.0, live=True)
    safe_torque_rate: float = parameter(1000.0, "torque-rate limit of the safe command [N m/s]",
                                        min=1e-6, max=1e5, live=True)
    qp_solver: str = parameter("daqp", "QP solver of the tick: daqp (dual active set, exact) or "
                               "osqp (ADMM, warm-started); docs/bench.md", choices=QP_SOLVERS)
    eps_abs: float = parameter(1e-06, "OSQP absolute tolerance (qp_solver osqp)", min=1e-12,
                               max=1.0)
    eps_rel: float = parameter(1e-06, "OSQP relative tolerance (qp_solver osqp)", min=0.0, max=1.0)
    max_iter: int = parameter(4000, "OSQP maximum iterations (qp_solver osqp)", min=1,
                              max=1_000_000)
    polishing: bool = parameter(True, "OSQP solution polishing (exact active-set solution; "
                                "qp_solver osqp)")
    lockstep: bool = parameter(True, "wait for the smoothed bounds of the current MPC step before "
                               "answering a state (docs/lockstep_protocol.md); false: answer at "
                               "once, only the first state waiting for the first bounds")
    thread_priority: int = parameter(40, "real time (lockstep false): SCHED_FIFO priority (1-99) "
                                     "of the node's thread and its middleware threads while it "
                                     "spins, between the sim's (50, 49) and the smoother's (1): "
                                     "every state is answered within its period while other "
                                     "work shares the cores; not permitted or one CPU only: a "
                                     "warning and the default scheduler; 0 = the default "
                                     "scheduler", min=0, max=99)
    late_state_horizon: float = parameter(0.005, "real time (lockstep false): a state answered "
                                          "more than half a step after its stamp (by the node's "
                                          "clock) is advanced by its age, at most this long, "
                                          "under the last commanded q̈ before the tick: the "
                                          "constraints hold where the arm is when the command "
                                          "applies [s]; 0 = answer it as it was", min=0.0,
                                          max=0.1, live=True)
    lockstep_wait_radii: bool = parameter(False, "in lockstep also wait for "
                                          "/constraints/smoothed_obstacle_radii (automatic once "
                                          "one was received)")
    mpc_step: float = parameter(MPC_STEP, "MPC step T of the smoother [s] (lockstep)", min=1e-5,
                                max=1.0, scenario="mpc_step")
    start_gate: tuple = parameter([""], START_GATE_TEXT.format(what="command", topics="its "
                                                                "command or diagnostics topic"),
                                  none=True)
    lockstep_timeout: float = parameter(0.5, "wall time to wait for smoothed bounds before "
                                        "answering with what is held [s]", min=1e-3, max=60.0,
                                        live=True)
    bound_timeout: float = parameter(0.1, "smoothed bounds older than this (sim time) are stale "
                                     "[s]", min=1e-4, max=10.0, live=True)
    future_tolerance: float = parameter(0.01, "smoothed stamps later than the state by more are "
                                        "refused [s] (one MPC step: a message stamped ahead never "
                                        "blocks the next on-time one)", min=0.0, max=10.0,
                                        live=True)
    state_velocity_margin: float = parameter(0.5, "a /joint_states velocity beyond (1 + this) x "
                                             "its URDF limit is not believed: safe command and "
                                             "ERROR", min=0.0, max=100.0, live=True)
    state_position_margin: float = parameter(0.2, "a /joint_states position beyond its URDF "
                                             "limits by more than this is not believed [rad]",
                                             min=0.0, max=10.0, live=True)
    stale_inflation: float = parameter(0.05, "radius inflation of a stale obstacle [m]", min=0.0,
                                       max=1.0, live=True)
    diagnostics_every: int = parameter(10, "publish diagnostics every N ticks (and on new issues)",
                                       min=1, max=100_000, live=True)
    log_throttle: float = parameter(1.0, "minimum wall time between two logs of the same kind [s]",
                                    min=0.0, max=3600.0, live=True)

    def check(self) -> None:
        super().check()
        self.check_start_gate()
        require(self.joint_limit_dt > self.dt, "joint_limit_dt (δt_c) must be larger than dt (§III.C)")
        require(self.obstacle_dt > self.dt, "obstacle_dt (δt_c) must be larger than dt (§III.C)")
        require(self.mpc_step >= self.dt, "mpc_step must be at least dt")
        require(len(self.sinusoid_centre) in (0, 3), "sinusoid_centre must be [0.0] (none) or 3 values, "
                                                  f"got {list(self.sinusoid_centre)}")
        require(len(self.sinusoid_axis) == 3 and np.linalg.norm(self.sinusoid_axis) > 0,
             f"sinusoid_axis must be 3 values, not all zero, got {list(self.sinusoid_axis)}")
        nc = self.n_contacts
        require(len(self.contact_normals) == 3 * nc, "contact_normals needs 3 values per contact frame"
             " (without contact_frames: 3, a contact at the task frame, or none)")
        require(all(np.linalg.norm(self.contact_normals[3 * i:3 * i + 3]) > 0 for i in range(nc)),
             "contact_normals must be non-zero")
        require(len(self.force_bound_ids) == nc, "force_bound_ids needs one id per contact frame")
        require(len(self.coupled_bound_matrix) == len(self.coupled_bound_ids) * nc,
             "coupled_bound_matrix must hold len(coupled_bound_ids) × len(contact_frames) values")
        require(len(self.obstacle_ids) == len(self.obstacle_radii),
             "obstacle_ids and obstacle_radii differ in length")
        require(len(set(self.obstacle_ids)) == len(self.obstacle_ids) and all(self.obstacle_ids),
             "obstacle ids must be distinct and not empty")

    @property
    def in_contact(self) -> bool:
        return self.task_mode == "force"

    @property
    def n_contacts(self) -> int:
        """The contacts: one per contact frame; without contact frames one at the task frame if
        contact_normals gives its normal, none if it is empty."""
        return len(self.contact_frames) or min(len(self.contact_normals) // 3, 1)

    def normals(self) -> list[np.ndarray]:
        return [np.asarray(self.contact_normals[3 * i:3 * i + 3], float)
                for i in range(self.n_contacts)]

    def check_robot(self, robot) -> None:
        """The check that needs the robot (a models.robot_model.RobotModel), before a controller
        is built: joint_limit_margin leaves a range inside every joint's limits (ConfigError
        naming them; the frames are checked where the robot is loaded, scenario_robot_model)."""
        lim = robot.limits
        problem = margin_problem(robot.joint_names, lim.q_min, lim.q_max, self.joint_limit_margin)
        if problem:
            raise ConfigError(f"{problem} ({robot.urdf_path})")

    def with_frames(self, robot) -> "ControllerConfig":
        """This config on ``robot`` (a models.robot_model.RobotModel): the task frame named
        (its tip for ""), the contact frames named (the task frame for none)."""
        task = robot.task_frame(self.task_frame)
        contacts = tuple(self.contact_frames) or (task,) * self.n_contacts
        return self.replace(task_frame=task, contact_frames=contacts)
