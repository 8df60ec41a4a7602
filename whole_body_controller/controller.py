"""One control tick of the whole-body torque controller: state in -> τ out (paper eq. 10).

:class:`WholeBodyController` builds the QP once from one object per task and per constraint
(tasks/, constraints/), each owning a fixed part of the Hessian or a fixed slice of rows, and
every tick:

1. ``RobotState.update`` (Pinocchio: M, h, Jacobians, J̇q̇, distances) for (q, q̇, obstacle centres);
2. each task adds its cost, each constraint writes its rows (values only, fixed sparsity);
3. The QP solver (DAQP by default, or OSQP: ``qp_solver``) solves, warm-started. Fallbacks, counted and reported:
   - the hard QP fails (infeasible, max_iter, non-finite data, exception) -> the *relaxed* QP with
     one slack per relaxable row (joint position/velocity limits, obstacles, force bounds) and a
     large slack weight;
   - that fails too, or the state is invalid -> the *safe command*: damped hold with gravity
     compensation τ = g(q) - D q̇ (Pinocchio), approached from the previous torque at most at
     ``safe_torque_rate`` [N m/s];
4. τ is checked finite and clipped to the torque limits (eq. 6), always.

The returned :class:`TickResult` carries τ, q̈, F_c, the solver status and time, the slack used,
the active constraints (row labels) and the fallback taken. No ROS here.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from smooth_constraint_control.models.robot_model import RobotModel

from .bound_inputs import ObstacleState
from .constraints import (ContactForceBound, CoupledForceBound, EquationOfMotion, JointPositionLimit,
                          JointVelocityLimit, ObstacleAvoidance, RigidContact, TorqueLimit)
from .qp import DaqpSolver, OsqpSolver, QPStructure, Variables
from .references import SinusoidReference, hold_reference
from .robot_state import RobotState
from .tasks import ContactForceTask, FrameTask, MinJerkTask, PostureTask, Regularization

TASK_MODES = ("motion", "force")


@dataclass
class ControllerConfig:
    """Everything the controller needs (the node's parameters without ROS)."""

    task_mode: str = "motion"
    task_frame: str = "tool_tip"
    dt: float = 0.001
    joint_limit_dt: float = 0.1          # δt_c of eq. 4-5
    obstacle_dt: float = 0.05            # δt_c of eq. 8
    joint_limit_margin: float = 0.04     # [rad], see joint_position_limit.py
    kp_position: float = 400.0
    kd_position: float = 40.0
    max_position_error: float = 0.02     # [m] saturation of ‖x^ref - x‖ in the PD (0 = none)
    kp_orientation: float = 400.0
    kd_orientation: float = 40.0
    weight_position: float = 1.0         # Q (eq. 10)
    weight_orientation: float = 1.0
    weight_force: float = 1.0
    posture_kp: float = 10.0
    posture_kd: float = 6.0
    posture_weight: float = 1e-3
    min_jerk_weight: float = 1e-3        # W of the min-jerk term (§IV.A)
    regularization: float = 1e-6         # R (eq. 10)
    sinusoid_centre: list = field(default_factory=list)   # [] = frame position at the first tick
    sinusoid_amplitude: float = 0.15
    sinusoid_frequency: float = 0.25
    sinusoid_axis: list = field(default_factory=lambda: [0.0, 1.0, 0.0])
    force_reference: float = 20.0        # F_ref [N] along the contact normal (force on the robot)
    contact_frames: list = field(default_factory=lambda: ["tool_tip"])
    contact_normals: list = field(default_factory=lambda: [0.0, 0.0, 1.0])  # 3 per contact
    force_bound_ids: list = field(default_factory=lambda: ["contact_normal"])  # 1 per contact
    contact_directions: str = "normal"
    coupled_bound_matrix: list = field(default_factory=list)  # rows × contacts, flattened
    coupled_bound_ids: list = field(default_factory=list)
    obstacle_ids: list = field(default_factory=lambda: ["obstacle_1"])
    obstacle_radii: list = field(default_factory=lambda: [0.05])
    safety_distance: float = 0.01
    obstacle_activation_distance: float = 0.2  # [m] broadphase, see robot_state.py
    slack_weight: float = 1e6
    safe_damping: float = 5.0            # D of the safe command [N m s/rad]
    safe_torque_rate: float = 1000.0     # [N m/s]
    qp_solver: str = "daqp"              # "daqp" | "osqp" (qp.py; benchmarks/controller_tick.py)
    eps_abs: float = 1e-6
    eps_rel: float = 1e-6
    max_iter: int = 4000
    polishing: bool = True

    def validate(self, nv: int | None = None) -> None:
        """ValueError naming the first bad field."""
        def need(cond, msg):
            if not cond:
                raise ValueError(msg)
        need(self.task_mode in TASK_MODES, f"task_mode must be one of {TASK_MODES}, not {self.task_mode!r}")
        need(self.dt > 0, "dt must be > 0")
        need(self.joint_limit_dt > self.dt, "joint_limit_dt (δt_c) must be larger than dt (§III.C)")
        need(self.obstacle_dt > self.dt, "obstacle_dt (δt_c) must be larger than dt (§III.C)")
        for name in ("joint_limit_margin", "kp_position", "kd_position", "max_position_error",
                     "kp_orientation",
                     "kd_orientation", "weight_position", "weight_orientation", "weight_force",
                     "posture_kp", "posture_kd", "posture_weight", "min_jerk_weight",
                     "regularization", "sinusoid_amplitude", "sinusoid_frequency",
                     "safety_distance", "obstacle_activation_distance", "safe_damping", "eps_abs", "eps_rel"):
            v = getattr(self, name)
            need(np.isfinite(v) and v >= 0, f"{name} must be finite and >= 0, got {v}")
        need(self.regularization > 0, "regularization (R) must be > 0 (strict convexity)")
        need(self.slack_weight > 0 and self.safe_torque_rate > 0, "slack_weight, safe_torque_rate > 0")
        need(self.max_iter > 0, "max_iter must be > 0")
        need(self.qp_solver in ("osqp", "daqp"), f"qp_solver must be 'osqp' or 'daqp', got {self.qp_solver!r}")
        need(np.isfinite(self.force_reference), "force_reference must be finite")
        need(len(self.sinusoid_centre) in (0, 3), "sinusoid_centre must be [] or 3 values")
        need(len(self.sinusoid_axis) == 3, "sinusoid_axis must have 3 values")
        nc = len(self.contact_frames)
        need(len(self.contact_normals) == 3 * nc, "contact_normals needs 3 values per contact frame")
        need(all(np.linalg.norm(self.contact_normals[3 * i:3 * i + 3]) > 0 for i in range(nc)),
             "contact_normals must be non-zero")
        need(len(self.force_bound_ids) == nc, "force_bound_ids needs one id per contact frame")
        need(len(self.coupled_bound_matrix) == len(self.coupled_bound_ids) * nc,
             "coupled_bound_matrix must hold len(coupled_bound_ids) × len(contact_frames) values")
        need(self.contact_directions in ("normal", "all"), "contact_directions: 'normal' or 'all'")
        need(len(self.obstacle_ids) == len(self.obstacle_radii),
             "obstacle_ids and obstacle_radii differ in length")
        need(len(set(self.obstacle_ids)) == len(self.obstacle_ids), "duplicate obstacle ids")
        need(all(r >= 0 for r in self.obstacle_radii), "obstacle_radii must be >= 0")
        need(self.task_mode != "force" or nc > 0, "task_mode 'force' needs a contact frame")

    @property
    def in_contact(self) -> bool:
        return self.task_mode == "force"

    def normals(self) -> list[np.ndarray]:
        return [np.asarray(self.contact_normals[3 * i:3 * i + 3], float)
                for i in range(len(self.contact_frames))]


@dataclass
class TickContext:
    """What varies per tick besides the robot state (read by tasks and constraints)."""

    t: float
    in_contact: bool
    frame_reference: object
    obstacles: dict
    force_limits: dict
    qdd_prev: np.ndarray | None


@dataclass
class TickResult:
    tau: np.ndarray
    qdd: np.ndarray | None
    forces: np.ndarray | None        # (n_contacts, 3) world frame, on the robot
    status: str                      # solver status of the accepted solve, or why not
    fallback: str                    # "none" | "slack" | "safe"
    solve_time: float                # [s] wall time of all solves this tick
    tick_time: float                 # [s] wall time of the whole tick
    iterations: int
    slack_max: float
    active: list[str]
    min_distance: dict               # obstacle id -> min signed distance [m]
    task_error: np.ndarray | None    # [x_ref - x; orientation error]
    reason: str = ""


@dataclass
class Counters:
    ticks: int = 0
    hard_failures: int = 0
    slack_used: int = 0
    safe_commands: int = 0


class WholeBodyController:
    """The QP (eq. 10) over χ = [q̈, τ, F_c] of one fixed-base robot."""

    def __init__(self, robot: RobotModel, config: ControllerConfig | None = None):
        self.robot = robot
        self.config = config or ControllerConfig()
        self.config.validate()
        cfg = self.config
        nv = robot.nv
        lim = robot.limits
        self.var = Variables(nv, len(cfg.contact_frames))
        frames = [cfg.task_frame, *cfg.contact_frames]
        self.state = RobotState(robot, frames, cfg.obstacle_ids, cfg.obstacle_activation_distance)
        normals = cfg.normals()
        joints = robot.joint_names
        self.frame_task = FrameTask(self.var, cfg.task_frame, cfg.kp_position, cfg.kd_position,
                                    cfg.kp_orientation, cfg.kd_orientation,
                                    cfg.weight_position, cfg.weight_orientation,
                                    cfg.max_position_error)
        self.posture_task = PostureTask(self.var, cfg.posture_kp, cfg.posture_kd, cfg.posture_weight)
        self.force_task = ContactForceTask(self.var, normals, cfg.force_reference, cfg.weight_force)
        self.min_jerk_task = MinJerkTask(self.var, cfg.min_jerk_weight)
        self.regularization = Regularization(self.var, cfg.regularization, cfg.regularization,
                                             cfg.regularization)
        self.tasks = [self.frame_task, self.posture_task, self.force_task, self.min_jerk_task,
                      self.regularization]
        self.eom = EquationOfMotion(self.var, cfg.contact_frames)
        self.rigid_contact = RigidContact(self.var, cfg.contact_frames, normals, cfg.contact_directions)
        self.position_limit = JointPositionLimit(self.var, lim.q_min, lim.q_max, cfg.joint_limit_dt,
                                                 cfg.joint_limit_margin, joints)
        self.velocity_limit = JointVelocityLimit(self.var, lim.qd_max, cfg.joint_limit_dt, joints)
        self.torque_limit = TorqueLimit(self.var, lim.tau_max, joints)
        self.obstacle = ObstacleAvoidance(self.var, cfg.obstacle_ids, self.state.pair_names,
                                          cfg.obstacle_dt, cfg.safety_distance)
        self.force_bound = ContactForceBound(self.var, cfg.contact_frames, normals, cfg.force_bound_ids)
        self.coupled_bound = CoupledForceBound(self.var, normals, cfg.coupled_bound_matrix,
                                               cfg.coupled_bound_ids)
        self.constraints = [self.eom, self.rigid_contact, self.torque_limit, self.position_limit,
                            self.velocity_limit, self.obstacle, self.force_bound, self.coupled_bound]
        self.structure = QPStructure(self.var)
        for piece in self.tasks:
            piece.declare(self.structure)
        for c in self.constraints:
            c.declare(self.structure)
        self.structure.freeze()
        self.problem = self.structure.new_problem()
        if cfg.qp_solver == "daqp":
            self.solver = DaqpSolver(self.structure, cfg.slack_weight)
        else:
            self.solver = OsqpSolver(self.structure, cfg.slack_weight, eps_abs=cfg.eps_abs,
                                     eps_rel=cfg.eps_rel, max_iter=cfg.max_iter,
                                     polishing=cfg.polishing)
        centre = np.asarray(cfg.sinusoid_centre, float) if len(cfg.sinusoid_centre) else None
        self.reference = SinusoidReference(centre, cfg.sinusoid_amplitude, cfg.sinusoid_frequency,
                                           np.asarray(cfg.sinusoid_axis, float))
        ineq = np.ones(self.structure.m, dtype=bool)
        for c in (self.eom, self.rigid_contact):
            ineq[c.block.rows] = False
        self._ineq = ineq  # rows of the inequality constraints (G χ ≤ h of eq. 3)
        self.tau_max = np.asarray(lim.tau_max, float)
        self.counters = Counters()
        self.tau_prev: np.ndarray | None = None
        self.qdd_prev: np.ndarray | None = None
        self.last_good_q: np.ndarray | None = None
        self._pin_data = robot.model.createData()
        self._pw_key = self._pw = None
        self._lu_buf = np.empty((2, self.structure.m))
        self._gap_sign = np.array([[-1.0], [1.0]])
        #: fill TickResult.active every tick; when False it stays empty and last_active_set()
        #: gives the last tick's set on demand (the node: only for the ticks it publishes)
        self.report_active = True
        self._last_solution = None

    # -- run-time tuning ---------------------------------------------------------------------------
    def set_gains(self, **values) -> None:
        """Change non-structural values (gains, weights, δt_c, F_ref, safety distance) at run time."""
        cfg = self.config
        trial = ControllerConfig(**{**cfg.__dict__, **values})
        trial.validate()
        self.config = trial
        ft = self.frame_task
        ft.kp_pos, ft.kd_pos = trial.kp_position, trial.kd_position
        ft.max_error = trial.max_position_error
        ft.kp_rot, ft.kd_rot = trial.kp_orientation, trial.kd_orientation
        ft.weight_pos, ft.weight_rot = trial.weight_position, trial.weight_orientation
        pt = self.posture_task
        pt.kp, pt.kd, pt.weight = trial.posture_kp, trial.posture_kd, trial.posture_weight
        self.force_task.f_ref, self.force_task.weight = trial.force_reference, trial.weight_force
        self.min_jerk_task.weight = trial.min_jerk_weight
        r = trial.regularization
        self.regularization.r = (r, r, r)
        self.position_limit.dt_c = self.velocity_limit.dt_c = trial.joint_limit_dt
        self.obstacle.dt_c, self.obstacle.safety_distance = trial.obstacle_dt, trial.safety_distance
        self.solver.slack_weight = trial.slack_weight
        self.reference.amplitude = trial.sinusoid_amplitude
        self.reference.frequency = trial.sinusoid_frequency

    # -- the tick ----------------------------------------------------------------------------------
    def valid_state(self, q, qd) -> str:
        """'' if (q, q̇) is usable, else why not."""
        nv = self.var.nv
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        if q.shape != (nv,) or qd.shape != (nv,):
            return f"state has {q.size} positions and {qd.size} velocities for {nv} joints"
        # fast path: a finite sum means every entry is finite; else check each (a sum of finite
        # values may overflow)
        if not math.isfinite(float(q.sum() + qd.sum())) \
                and not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            return "state contains NaN or inf"
        return ""

    def tick(self, t: float, q, qd, obstacles: dict[str, ObstacleState] | None = None,
             force_limits: dict[str, float] | None = None) -> TickResult:
        """τ for the state (q, q̇) at sim time t, with the smoothed bounds evaluated at t."""
        t0 = time.perf_counter()
        self.counters.ticks += 1
        why = self.valid_state(q, qd)
        if why or not np.isfinite(t):
            return self.safe_command(why or "tick time is not finite", t0=t0)
        try:
            return self._tick(float(t), np.asarray(q, float), np.asarray(qd, float),
                              obstacles or {}, force_limits or {}, t0)
        except Exception as exc:  # noqa: BLE001 - never let a tick raise: safe command instead
            return self.safe_command(f"exception in tick: {type(exc).__name__}: {exc}", q, qd, t0=t0)

    def _tick(self, t, q, qd, obstacles, force_limits, t0) -> TickResult:
        cfg = self.config
        for oid, o in obstacles.items():
            if not _obstacle_finite(o):
                return self.safe_command(f"non-finite state of obstacle '{oid}'", q, qd, t0=t0)
        if not all(math.isfinite(v) for v in force_limits.values()):
            return self.safe_command("non-finite force limit", q, qd, t0=t0)
        self.last_good_q = q.copy()
        st = self.state
        st.update(q, qd, {k: o.centre for k, o in obstacles.items()},
                  {k: o.radius for k, o in obstacles.items()})
        fs = st.frames[cfg.task_frame]
        if not self.reference.initialised:
            self.reference.initialise(fs.position, fs.rotation)
        if cfg.in_contact:
            ref = hold_reference(self.reference.centre, self.reference.rotation)
        else:
            ref = self.reference.at(t)
        self.frame_task.position_weight = self._position_weight(cfg)
        ctx = TickContext(t, cfg.in_contact, ref, obstacles, force_limits, self.qdd_prev)
        pb = self.problem
        pb.reset_cost()
        for task in self.tasks:
            task.add(st, ctx, pb)
        for c in self.constraints:
            c.write(st, ctx, pb)
        res = self.solver.solve(pb)
        solve_time, iters = res.solve_time, res.iterations
        fallback, status = "none", res.status
        if not res.ok:
            self.counters.hard_failures += 1
            hard_status = res.status
            res = self.solver.solve(pb, relaxed=True)
            solve_time += res.solve_time
            iters += res.iterations
            if not res.ok:
                return self.safe_command(f"QP failed ({hard_status}), relaxed QP failed ({res.status})",
                                         q, qd, t0=t0, solve_time=solve_time, status=res.status)
            fallback, status = "slack", f"{hard_status} -> relaxed {res.status}"
            self.counters.slack_used += 1
        x = res.x
        tau = x[self.var.tau]
        if not np.all(np.isfinite(tau)):
            return self.safe_command("non-finite torque from the QP", q, qd, t0=t0,
                                     solve_time=solve_time, status=status)
        tau = np.clip(tau, -self.tau_max, self.tau_max)
        self.tau_prev = tau.copy()
        self.qdd_prev = x[self.var.qdd].copy()
        self._last_solution = (x, res.slack)
        slack_max = float(np.max(np.abs(res.slack))) if res.slack is not None and res.slack.size else 0.0
        return TickResult(
            tau=tau, qdd=x[self.var.qdd].copy(), forces=x[self.var.force].reshape(-1, 3).copy(),
            status=status, fallback=fallback, solve_time=solve_time,
            tick_time=time.perf_counter() - t0, iterations=iters, slack_max=slack_max,
            active=self.active_set(x, res.slack) if self.report_active else [],
            min_distance={k: float(np.min(v)) for k, v in self.obstacle.last_distance.items()},
            task_error=self.frame_task.last_error.copy())

    def _position_weight(self, cfg: ControllerConfig) -> np.ndarray:
        """The frame task's position weight: I, or I - n n^T in force mode (one array per mode)."""
        key = (cfg.in_contact, tuple(cfg.contact_normals[:3]))
        if self._pw_key != key:
            if cfg.in_contact:
                n = cfg.normals()[0]
                n = n / np.linalg.norm(n)
                self._pw = np.eye(3) - np.outer(n, n)
            else:
                self._pw = np.eye(3)
            self._pw_key = key
        return self._pw

    def last_active_set(self) -> list[str]:
        """The active set of the last tick's solution (empty after a safe command). Valid until
        the next tick, which rewrites the problem's rows."""
        return [] if self._last_solution is None else self.active_set(*self._last_solution)

    def active_set(self, x: np.ndarray, slack=None, tol: float = 1e-5) -> list[str]:
        """Labels of the inequality rows (eq. 3) at a bound (|A x - bound| ≤ tol (1 + |bound|)).

        Infinite bounds are clipped to ±1e30 (OSQP's infinity), which no |A x| reaches, so they
        are never at a bound: the same set as masking them out, with fewer numpy calls."""
        pb = self.problem
        ax = pb.A @ x
        if slack is not None:
            ax += slack
        lu = np.vstack((pb.l, pb.u)) if pb._lu is None else pb._lu
        lu = np.maximum(lu, -1e30, out=self._lu_buf)
        np.minimum(lu, 1e30, out=lu)
        thr = np.abs(lu)            # tol (1 + |bound|)
        thr *= tol
        thr += tol
        gap = lu - ax               # [l - A x; u - A x]
        gap *= self._gap_sign       # [A x - l; u - A x] ≤ tol (1 + |bound|): at the bound
        hit = gap <= thr
        hit[0] |= hit[1]
        hit[0] &= self._ineq
        labels = self.structure.labels
        return [labels[i] for i in np.flatnonzero(hit[0])]

    # -- fallback 2 --------------------------------------------------------------------------------
    def safe_command(self, reason: str, q=None, qd=None, t0: float | None = None,
                     solve_time: float = 0.0, status: str = "not_solved") -> TickResult:
        """Damped hold with gravity compensation, torque-rate limited, within the torque limits.

        τ* = g(q) - D q̇ (Pinocchio ``computeGeneralizedGravity``) at the given state, or at the last
        good q with q̇ = 0 when the state is unusable (zero torque if none was ever received);
        τ = τ_prev + clip(τ* - τ_prev, ±rate·dt), then clipped to ±τ_max.
        """
        t0 = time.perf_counter() if t0 is None else t0
        self.counters.safe_commands += 1
        self._last_solution = None
        nv = self.var.nv
        target = np.zeros(nv)
        model = self.robot.model
        try:
            if q is not None and not self.valid_state(q, qd):
                q, qd = np.asarray(q, float), np.asarray(qd, float)
                g = pin.computeGeneralizedGravity(model, self._pin_data, q)
                target = g - self.config.safe_damping * qd
            elif self.last_good_q is not None:
                target = pin.computeGeneralizedGravity(model, self._pin_data, self.last_good_q).copy()
        except Exception:  # noqa: BLE001 - keep the zero target
            target = np.zeros(nv)
        if not np.all(np.isfinite(target)):
            target = np.zeros(nv)
        if self.tau_prev is not None:
            step = self.config.safe_torque_rate * self.config.dt
            tau = self.tau_prev + np.clip(target - self.tau_prev, -step, step)
        else:
            tau = target
        tau = np.clip(tau, -self.tau_max, self.tau_max)
        self.tau_prev = tau.copy()
        self.qdd_prev = None
        return TickResult(tau=tau, qdd=None, forces=None, status=status, fallback="safe",
                          solve_time=solve_time, tick_time=time.perf_counter() - t0, iterations=0,
                          slack_max=0.0, active=[], min_distance={}, task_error=None, reason=reason)


def _obstacle_finite(o: ObstacleState) -> bool:
    """Every number of an obstacle state finite (fast path: a finite sum; else each checked)."""
    try:
        total = float(o.centre.sum() + o.velocity.sum() + o.acceleration.sum()) + o.radius \
            + o.radius_rate
        if math.isfinite(total):
            return True
    except (AttributeError, TypeError, ValueError):  # not arrays: the general check below
        pass
    return bool(np.all(np.isfinite(o.centre)) and np.all(np.isfinite(o.velocity))
                and np.all(np.isfinite(o.acceleration)) and np.isfinite(o.radius)
                and np.isfinite(o.radius_rate))
