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
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.models.robot_model import RobotModel
from smooth_constraint_control.qp_support import fixed_order as fo

from .bound_inputs import ObstacleState
from .obstacle_batch import ObstacleBatch, why_not_gathered
from .compiled_build import CompiledBuild, load_kernels, warm_up
from .config import ControllerConfig
from .constraints import (ContactForceBound, CoupledForceBound, EquationOfMotion, JointPositionLimit,
                          JointVelocityLimit, ObstacleAvoidance, RigidContact, TorqueLimit)
from .daqp_solver import DaqpSolver
from .osqp_solver import OsqpSolver
from .qp import QPStructure, Variables
from .references import SinusoidReference, hold_reference
from .robot_state import RobotState
from .tasks import ContactForceTask, FrameTask, MinJerkTask, PostureTask, Regularization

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
    late_states: int = 0         # real time: states advanced to where the arm is (late_state)


class WholeBodyController:
    """The QP (eq. 10) over χ = [q̈, τ, F_c] of one fixed-base robot."""

    def __init__(self, robot: RobotModel, config: ControllerConfig | None = None, *,
                 compiled: bool | None = None, native: bool = True):
        """``compiled``: the compiled hot path (:mod:`.compiled`, numba): None = if numba is
        installed, True = required, False = the NumPy reference (the same τ to ~1e-13 N m).
        ``native``: on it, the model update and log3 in C++ where built (:mod:`.native_update`)."""
        self.robot = robot
        self.config = cfg = (config or ControllerConfig()).with_frames(robot)
        nv = robot.nv
        lim = robot.limits
        self.var = Variables(nv, len(cfg.contact_frames))
        frames = [cfg.task_frame, *cfg.contact_frames]
        kernels = None if compiled is False else load_kernels()
        if compiled and kernels is None:
            raise ImportError("compiled=True needs numba (the compiled hot path)")
        self.state = RobotState(robot, frames, cfg.obstacle_ids, cfg.obstacle_activation_distance,
                                kernels=kernels, native=native and kernels is not None)
        normals = cfg.normals()
        joints = robot.joint_names
        self.frame_task = FrameTask(self.var, cfg.task_frame)
        self.posture_task = PostureTask(self.var)
        self.force_task = ContactForceTask(self.var, normals)
        self.min_jerk_task = MinJerkTask(self.var)
        self.regularization = Regularization(self.var)
        self.tasks = [self.frame_task, self.posture_task, self.force_task, self.min_jerk_task,
                      self.regularization]
        self.eom = EquationOfMotion(self.var, cfg.contact_frames)
        self.rigid_contact = RigidContact(self.var, cfg.contact_frames, normals, cfg.contact_directions)
        self.position_limit = JointPositionLimit(self.var, lim.q_min, lim.q_max,
                                                 cfg.joint_limit_margin, joints)
        self.velocity_limit = JointVelocityLimit(self.var, lim.qd_max, joints)
        self.torque_limit = TorqueLimit(self.var, lim.tau_max, joints)
        self.obstacle = ObstacleAvoidance(self.var, cfg.obstacle_ids, self.state.pair_names)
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
            self.solver = DaqpSolver(self.structure, kernels=kernels)
        else:
            self.solver = OsqpSolver(self.structure, eps_abs=cfg.eps_abs, eps_rel=cfg.eps_rel,
                                     max_iter=cfg.max_iter, polishing=cfg.polishing)
        centre = np.asarray(cfg.sinusoid_centre, float) if len(cfg.sinusoid_centre) else None
        self.reference = SinusoidReference(centre, cfg.sinusoid_amplitude, cfg.sinusoid_frequency,
                                           np.asarray(cfg.sinusoid_axis, float))
        ineq = np.ones(self.structure.m, dtype=bool)
        for c in (self.eom, self.rigid_contact):
            ineq[c.block.rows] = False
        self._ineq = ineq  # rows of the inequality constraints (G χ ≤ h of eq. 3)
        self.tau_max = np.asarray(lim.tau_max, float)
        self._neg_tau_max = -self.tau_max
        self._slices = (self.var.qdd, self.var.tau, self.var.force)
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
        #: the compiled QP build (None: the pieces build every tick)
        self.compiled = CompiledBuild.create(self, kernels, native=self.state.native is not None)
        self._configure(cfg)
        if kernels is not None and not warm_up(type(self), robot, cfg):
            if compiled:
                raise RuntimeError("the compiled hot path failed its warm-up tick")
            self.compiled = self.state.kernels = self.solver.kernels = None  # the reference path
            self.state.native = None
            self.solver.native = None

    # -- run-time tuning ---------------------------------------------------------------------------
    def _configure(self, cfg: ControllerConfig) -> None:
        """Give every piece its live values (gains, weights, δt_c, d_safe, F_ref, ...)."""
        for piece in (*self.tasks, *self.constraints, self.solver, self.reference):
            piece.configure(cfg)
        if self.compiled is not None:
            self.compiled.configure()

    def reconfigure(self, config: ControllerConfig) -> None:
        """Apply a new config on the running controller: only its ``live`` parameters may differ
        (ConfigError naming the others, nothing changed); the pieces take their new values."""
        config = config.with_frames(self.robot)
        fixed = [n for n in self.config.changed(config) if not ControllerConfig.spec(n).live]
        if fixed:
            raise ConfigError(f"{', '.join(fixed)}: fixed at start-up (not live)")
        self.config = config
        self._configure(config)

    # -- the tick ----------------------------------------------------------------------------------
    def valid_state(self, q, qd) -> str:
        """'' if (q, q̇) is usable, else why not."""
        nv = self.var.nv
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        if q.shape != (nv,) or qd.shape != (nv,):
            return f"state has {q.size} positions and {qd.size} velocities for {nv} joints"
        # fast path: a finite sum of squares means every entry is finite; else check each (it
        # may overflow on finite values)
        if not math.isfinite(q.dot(q) + qd.dot(qd)) \
                and not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            return "state contains NaN or inf"
        return ""

    def tick(self, t: float, q, qd, obstacles: dict[str, ObstacleState] | None = None,
             force_limits: dict[str, float] | None = None) -> TickResult:
        """τ for the state (q, q̇) at sim time t, with the smoothed bounds evaluated at t."""
        t0 = time.perf_counter()
        self.counters.ticks += 1
        why = self.valid_state(q, qd)
        if why or not math.isfinite(t):
            return self.safe_command(why or "tick time is not finite", t0=t0)
        try:
            return self._tick(float(t), np.asarray(q, float), np.asarray(qd, float),
                              obstacles or {}, force_limits or {}, t0)
        except Exception as exc:  # noqa: BLE001 - never let a tick raise: safe command instead
            return self.safe_command(f"exception in tick: {type(exc).__name__}: {exc}", q, qd, t0=t0)

    def _tick(self, t, q, qd, obstacles, force_limits, t0) -> TickResult:
        batch = self.state.gather(obstacles)
        if batch is None or not batch.finite():
            return self.safe_command(why_not_gathered(obstacles, self.config.obstacle_ids),
                                     q, qd, t0=t0)
        if force_limits and not math.isfinite(sum(force_limits.values())) \
                and not all(math.isfinite(v) for v in force_limits.values()):
            return self.safe_command("non-finite force limit", q, qd, t0=t0)
        st = self.state
        st.update(q, qd, batch=batch)
        self.last_good_q = st.q          # the state's own copy of q (a new array every update)
        min_distance, task_error = self.build_qp(t, obstacles, force_limits, batch)
        pb = self.problem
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
        s_qdd, s_tau, s_force = self._slices
        tau = x[s_tau]
        if not math.isfinite(tau.dot(tau)) and not np.all(np.isfinite(tau)):
            return self.safe_command("non-finite torque from the QP", q, qd, t0=t0,
                                     solve_time=solve_time, status=status)
        tau = np.maximum(tau, self._neg_tau_max)          # clip to ±τ_max (a new array)
        np.minimum(tau, self.tau_max, out=tau)
        self.tau_prev = tau.copy()
        qdd = x[s_qdd].copy()
        self.qdd_prev = qdd.copy()
        self._last_solution = (x, res.slack)
        slack_max = float(np.max(np.abs(res.slack))) if res.slack is not None and res.slack.size else 0.0
        return TickResult(
            tau=tau, qdd=qdd, forces=x[s_force].reshape(-1, 3).copy(),
            status=status, fallback=fallback, solve_time=solve_time,
            tick_time=time.perf_counter() - t0, iterations=iters, slack_max=slack_max,
            active=self.active_set(x, res.slack) if self.report_active else [],
            min_distance=min_distance, task_error=task_error.copy())

    def build_qp(self, t: float, obstacles: dict, force_limits: dict,
                 batch: ObstacleBatch | None = None):
        """The QP of eq. 10 for the state just given to ``self.state`` (step 2 of the tick), into
        ``self.problem``: by the compiled kernel once the pieces built a first tick (their
        constants), else by the pieces. ``batch``: ``obstacles`` gathered (the tick has it).
        Returns ({obstacle id: min signed distance}, task error)."""
        cfg = self.config
        fs = self.state.frames[cfg.task_frame]
        if not self.reference.initialised:
            self.reference.initialise(fs.position, fs.rotation)
        self.frame_task.position_weight = self._position_weight(cfg)
        fast = self.compiled
        if fast is not None and fast.ready(cfg.in_contact):
            if batch is None:
                batch = self.state.gather(obstacles)
            return fast.build(t, batch, force_limits, self.qdd_prev, self.problem)
        out = self._build(t, cfg, obstacles, force_limits)
        if fast is not None:
            fast.prepare(cfg.in_contact)
        return out

    def _build(self, t, cfg, obstacles, force_limits):
        """The QP of this tick by the pieces (the reference path): each task adds its cost term,
        each constraint writes its rows; returns ({obstacle id: min d}, task error)."""
        st = self.state
        if cfg.in_contact:
            ref = hold_reference(self.reference.centre, self.reference.rotation)
        else:
            ref = self.reference.at(t)
        ctx = TickContext(t, cfg.in_contact, ref, obstacles, force_limits, self.qdd_prev)
        pb = self.problem
        pb.reset_cost()
        for task in self.tasks:
            task.add(st, ctx, pb)
        for c in self.constraints:
            c.write(st, ctx, pb)
        return ({k: float(np.min(v)) for k, v in self.obstacle.last_distance.items()},
                self.frame_task.last_error)

    def _position_weight(self, cfg: ControllerConfig) -> np.ndarray:
        """The frame task's position weight: I, or I - n n^T in force mode (one array per mode)."""
        key = (cfg.in_contact, tuple(cfg.contact_normals[:3]))
        if self._pw_key != key:
            if cfg.in_contact:
                n = cfg.normals()[0]
                n = n / fo.norm(n)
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
        ax = fo.matmul(pb.A, x)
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
        self.solver.discard_prepared()    # a build of this tick is never solved later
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
