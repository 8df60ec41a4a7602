"""The controller tick against its peers, in one process, taking turns on the same states.

The problem every peer solves is the E2 motion tick of whole_body_controller on the same LWR URDF
(paper eq. 10 with eq. 1-2, 4-6, 8): end-effector task (position + orientation, PD +
feed-forward on the sinusoid, §II.A), posture task, min-jerk term, regularisation, joint position /
velocity / torque bounds (δt_c as ours) and one obstacle row (eq. 8, the closest robot primitive
to the sphere), over χ = [q̈, τ] with the equation of motion as 7 equality rows. Peers:

- ``qpsolvers:<solver>``: the controller a user writes with ``qpsolvers`` — Pinocchio for the rows
  (:class:`PeerProblem`), then ``solve_qp(P, q, G, h, A, b, solver=s)`` cold every tick, for
  daqp, proxqp, quadprog and osqp (OSQP at our tolerances 1e-6);
- ``tsid_solver``: the same Python-built rows handed to TSID's own QP solver
  (``tsid.SolverHQuadProgFast`` on an ``HQPData``: level 0 the equality and inequality rows,
  level 1 the weighted cost terms);
- ``tsid``: TSID itself (``InverseDynamicsFormulationAccForce`` with ``TaskSE3Equality``,
  ``TaskJointPosture``, ``TaskJointPosVelAccBounds``, ``TaskActuationBounds``, C++ end to end).
  TSID has no distance task and no min-jerk term, and its joint bounds are its own formulation:
  this peer's problem is smaller (no obstacle row) and its τ differs from ours.

``ours`` is ``WholeBodyController.tick`` with its full E2 problem (17 variables, 19 obstacle rows,
contact rows, force bounds). The states are those of ours in closed loop (Pinocchio ABA, 1 ms),
recorded first; then each controller runs ``block`` consecutive ticks on them in turn, block after
block in a rotating order, so each runs warm (as alone) and a load change on this shared machine
hits all of them alike; the ratios ours/peer come from these samples (wall and thread CPU time).
Each peer's τ is compared with ours (max |Δτ|): the problems are the same up to the obstacle rows
(1 vs 19) and the contact-force variables, so the difference is ~ the solver tolerances.

    .venv/bin/python benchmarks/peers.py [--repetitions 3000] [--json]

TSID: ``tsid`` is imported when present. ``--tsid-python PY`` runs this file under another
interpreter (a separate venv where tsid works, see docs/bench.md) with ``--json`` and returns its
numbers, so every peer and ours are still timed in one process.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import warnings
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import machine, ratio, stats  # noqa: E402

from smooth_constraint_control.models.robot_model import load_robot_model  # noqa: E402
from whole_body_controller.bound_inputs import ObstacleState  # noqa: E402
from whole_body_controller.config import ControllerConfig
from whole_body_controller.controller import WholeBodyController  # noqa: E402
from whole_body_controller.references import SinusoidReference  # noqa: E402

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
Q0 = np.array([0.0, -0.6, 0.0, 1.5, 0.0, -1.0416, 0.0])
QPSOLVERS = ("daqp", "proxqp", "quadprog", "osqp")
BIG = 1e10  # "no bound" for solvers that want finite numbers


def e2_config(robot=None) -> ControllerConfig:
    """The E2 configuration of benchmarks/controller_tick.py (every constraint in the QP), its
    frames named on ``robot`` (default: the package's LWR; the task frame its URDF's tip)."""
    cfg = ControllerConfig(task_mode="motion", coupled_bound_matrix=[1.0],
                           coupled_bound_ids=["contact_total"], obstacle_ids=["obstacle_1"],
                           obstacle_radii=[0.05])
    return cfg.with_frames(robot if robot is not None else load_robot_model())


def e2_obstacle(robot) -> dict[str, ObstacleState]:
    """The static sphere of controller_tick.py: 0.12 m beside the tool at q0 along the sinusoid."""
    m = robot.model
    d = m.createData()
    pin.framesForwardKinematics(m, d, Q0)
    tip = d.oMf[m.getFrameId(robot.tip_frame)].translation.copy()
    return {"obstacle_1": ObstacleState(tip + np.array([0.0, 0.12, 0.0]), np.zeros(3), np.zeros(3),
                                        0.05, 0.0)}


class PeerProblem:
    """The rows a user builds with Pinocchio every tick, χ = [q̈, τ] (n = 14):

    cost ½ χ^T P χ + g^T χ:  ‖J q̈ + J̇q̇ - a^cmd‖² (§II.A, a^cmd = a^ref + K_p sat(e) + K_d ė),
    w_p ‖q̈ - q̈^cmd_posture‖², W ‖q̈ - q̈_prev‖², R ‖χ‖²                                  (eq. 10)
    equality  [M  -I] χ = -h                                                        (eq. 1-2)
    rows lo ≤ C χ ≤ hi: τ (eq. 6); q̈ of eq. 5 and eq. 4 scaled by 2/δt_c² and 1/δt_c; one
    obstacle row n^T J_p q̈ ≥ (2/δt_c²)(d_safe - d - ḋ δt_c) - n^T J̇_p q̇ + n^T c̈      (eq. 8)
    with d, n, p from coal (``computeDistances`` over the robot primitives and the sphere; the
    closest pair), J_p = J_v - [p - o_j]x J_ω of its joint j, J̇_p q̇ from the joint's classical
    acceleration (a_p = a_o + α x r + ω x (ω x r)).
    """

    def __init__(self, robot, cfg: ControllerConfig, radius: float):
        self.cfg = cfg
        m = self.model = robot.model
        self.data = m.createData()
        self.nv = nv = m.nv
        self.n = 2 * nv
        self.fid = m.getFrameId(cfg.task_frame)
        lim = robot.limits
        self.q_lo, self.q_hi = lim.q_min + cfg.joint_limit_margin, lim.q_max - cfg.joint_limit_margin
        self.qd_max, self.tau_max = np.array(lim.qd_max), np.array(lim.tau_max)
        gm = robot.collision_model.copy()
        robot_geoms = [i for i, g in enumerate(gm.geometryObjects) if g.parentJoint > 0]
        obj = pin.GeometryObject("obstacle", 0, 0, pin.SE3.Identity(), coal.Sphere(radius))
        obj.parentFrame = 0
        self.g_obs = gm.addGeometryObject(obj)
        for i in robot_geoms:
            gm.addCollisionPair(pin.CollisionPair(i, self.g_obs))
        self.gm, self.gd = gm, pin.GeometryData(gm)
        self.pair_joint = [gm.geometryObjects[i].parentJoint for i in robot_geoms]
        self.reference = SinusoidReference(None, cfg.sinusoid_amplitude, cfg.sinusoid_frequency,
                                           np.asarray(cfg.sinusoid_axis, float))
        self.q_post = None
        self.qdd_prev = None
        nc = 3 * nv + 1  # τ, position, velocity, obstacle
        self.P = np.zeros((self.n, self.n))
        self.g = np.zeros(self.n)
        self.A = np.zeros((nv, self.n))
        self.A[:, nv:] = -np.eye(nv)
        self.b = np.zeros(nv)
        self.C = np.zeros((nc, self.n))
        self.C[:nv, nv:] = np.eye(nv)
        self.C[nv:2 * nv, :nv] = np.eye(nv)
        self.C[2 * nv:3 * nv, :nv] = np.eye(nv)
        self.lo = np.zeros(nc)
        self.hi = np.zeros(nc)
        self.lo[:nv], self.hi[:nv] = -self.tau_max, self.tau_max
        self.hi[-1] = BIG
        self.distance = np.inf

    def update(self, t: float, q, qd, obstacle: ObstacleState) -> None:
        """Fill P, g, A, b, C, lo, hi for the state and the obstacle at tick time t."""
        cfg, m, d, nv = self.cfg, self.model, self.data, self.nv
        pin.computeAllTerms(m, d, q, qd)
        oMf = pin.updateFramePlacement(m, d, self.fid)
        J = pin.getFrameJacobian(m, d, self.fid, LWA)
        v = pin.getFrameVelocity(m, d, self.fid, LWA).vector
        a0 = pin.getFrameClassicalAcceleration(m, d, self.fid, LWA).vector
        if not self.reference.initialised:
            self.reference.initialise(oMf.translation, oMf.rotation)
            self.q_post = np.array(q, float)
        ref = self.reference.at(t)
        e = np.concatenate([ref.position - oMf.translation, pin.log3(ref.rotation @ oMf.rotation.T)])
        n_e = np.linalg.norm(e[:3])
        if cfg.max_position_error > 0 and n_e > cfg.max_position_error:   # ours: sat(e), frame_task.py
            e[:3] *= cfg.max_position_error / n_e
        kp = np.repeat([cfg.kp_position, cfg.kp_orientation], 3)
        kd = np.repeat([cfg.kd_position, cfg.kd_orientation], 3)
        cmd = np.concatenate([ref.acceleration, ref.angular_acceleration]) + kp * e \
            + kd * (np.concatenate([ref.velocity, ref.angular_velocity]) - v) - a0
        w = np.repeat([cfg.weight_position, cfg.weight_orientation], 3)
        P, g = self.P, self.g
        P[:] = 0.0
        g[:] = 0.0
        Pq = J.T @ (w[:, None] * J)
        gq = -J.T @ (w * cmd)
        post = cfg.posture_kp * (self.q_post - q) - cfg.posture_kd * qd
        Pq[np.diag_indices(nv)] += cfg.posture_weight
        gq -= cfg.posture_weight * post
        if self.qdd_prev is not None and cfg.min_jerk_weight > 0:
            Pq[np.diag_indices(nv)] += cfg.min_jerk_weight
            gq -= cfg.min_jerk_weight * self.qdd_prev
        P[:nv, :nv] = Pq
        P[np.diag_indices(self.n)] += cfg.regularization
        g[:nv] = gq
        self.A[:, :nv] = d.M
        np.negative(d.nle, out=self.b)
        dt = cfg.joint_limit_dt
        k = 2.0 / (dt * dt)
        pred = q + qd * dt
        self.lo[nv:2 * nv] = k * (self.q_lo - pred)
        self.hi[nv:2 * nv] = k * (self.q_hi - pred)
        self.lo[2 * nv:3 * nv] = (-self.qd_max - qd) / dt
        self.hi[2 * nv:3 * nv] = (self.qd_max - qd) / dt
        self._obstacle_row(q, qd, obstacle)

    def _obstacle_row(self, q, qd, obstacle: ObstacleState) -> None:
        cfg, m, d = self.cfg, self.model, self.data
        pin.updateGeometryPlacements(m, d, self.gm, self.gd)
        c = obstacle.centre
        self.gd.oMg[self.g_obs] = pin.SE3(np.eye(3), c)
        pin.computeDistances(self.gm, self.gd)
        res = self.gd.distanceResults
        dist = [r.min_distance for r in res]
        k = int(np.argmin(dist))
        r = res[k]
        p = np.asarray(r.getNearestPoint1())
        n = p - c
        n /= np.linalg.norm(n)
        j = self.pair_joint[k]
        Jj = pin.getJointJacobian(m, d, j, LWA)
        o = d.oMi[j].translation
        rr = p - o
        row = n @ Jj[:3] + np.cross(rr, n) @ Jj[3:]       # n^T (J_v - [r]x J_ω)
        vel = pin.getVelocity(m, d, j, LWA)
        acc_o = pin.getClassicalAcceleration(m, d, j, LWA).linear
        om, al = vel.angular, pin.getAcceleration(m, d, j, LWA).angular
        bias = n @ (acc_o + np.cross(al, rr) + np.cross(om, np.cross(om, rr)))
        dd = dist[k]
        d_dot = row @ qd - n @ obstacle.velocity - obstacle.radius_rate
        dt = cfg.obstacle_dt
        self.C[-1, :self.nv] = row
        self.lo[-1] = (cfg.safety_distance - dd - d_dot * dt) * (2.0 / (dt * dt)) - bias \
            + n @ obstacle.acceleration
        self.distance = dd

    def one_sided(self) -> tuple[np.ndarray, np.ndarray]:
        """G χ ≤ h of the rows (the obstacle row has no upper side): 43 rows for the LWR."""
        return np.vstack([self.C[:-1], -self.C]), np.concatenate([self.hi[:-1], -self.lo])


class QpsolversPeer:
    """``solve_qp(P, q, G, h, A, b, solver=s)`` on the PeerProblem rows, cold every tick."""

    def __init__(self, problem: PeerProblem, solver: str):
        import qpsolvers
        self.solve_qp = qpsolvers.solve_qp
        self.pb, self.solver = problem, solver
        self.name = f"qpsolvers:{solver}"
        self.options = dict(eps_abs=1e-6, eps_rel=1e-6, polishing=True) if solver == "osqp" else {}
        # osqp wants CSC matrices (qpsolvers warns and converts otherwise): the user converts
        self.sparse = solver == "osqp"
        if self.sparse:
            import scipy.sparse as sp
            self.csc = sp.csc_matrix
            warnings.filterwarnings("ignore", category=PendingDeprecationWarning, module="osqp")
        self.failures = 0

    def tick(self, t, q, qd, obstacle):
        pb = self.pb
        pb.update(t, q, qd, obstacle)
        G, h = pb.one_sided()
        P, A = pb.P, pb.A
        if self.sparse:
            P, G, A = self.csc(P), self.csc(G), self.csc(A)
        x = self.solve_qp(P, pb.g, G, h, A, pb.b, solver=self.solver, **self.options)
        if x is None or not np.all(np.isfinite(x)):
            self.failures += 1
            return None
        pb.qdd_prev = x[:pb.nv].copy()
        return x[pb.nv:]


class TsidSolverPeer:
    """The PeerProblem rows in TSID's ``HQPData`` solved by ``SolverHQuadProgFast``."""

    name = "tsid_solver"

    def __init__(self, problem: PeerProblem):
        import tsid
        self.pb = pb = problem
        n, nv = pb.n, pb.nv
        self.eom = tsid.ConstraintEquality("eom", pb.A, pb.b)
        self.rows = tsid.ConstraintInequality("bounds", pb.C, pb.lo, pb.hi)
        # the cost ½χ^T P χ + g^T χ as one least-squares term ‖L^T χ + L^{-1} g‖² with P = L L^T
        self.cost = tsid.ConstraintEquality("cost", np.eye(n), np.zeros(n))
        level0, level1 = tsid.ConstraintLevel(), tsid.ConstraintLevel()
        level0.append(1.0, self.eom)
        level0.append(1.0, self.rows)
        level1.append(1.0, self.cost)
        self.hqp = tsid.HQPData()
        self.hqp.append(level0)
        self.hqp.append(level1)
        self.solver = tsid.SolverHQuadProgFast("qp solver")
        self.solver.resize(n, nv, pb.C.shape[0])
        self.failures = 0

    def tick(self, t, q, qd, obstacle):
        pb = self.pb
        pb.update(t, q, qd, obstacle)
        L = np.linalg.cholesky(pb.P)
        self.cost.setMatrix(L.T)
        self.cost.setVector(-np.linalg.solve(L, pb.g))
        self.eom.setMatrix(pb.A)
        self.eom.setVector(pb.b)
        self.rows.setMatrix(pb.C)
        self.rows.setLowerBound(pb.lo)
        self.rows.setUpperBound(pb.hi)
        out = self.solver.solve(self.hqp)
        if out.status != 0:
            self.failures += 1
            return None
        x = np.asarray(out.x)
        pb.qdd_prev = x[:pb.nv].copy()
        return x[pb.nv:]


class TsidPeer:
    """TSID's own formulation: SE3 task, posture, joint pos/vel/acc bounds, actuation bounds."""

    name = "tsid"

    def __init__(self, robot, cfg: ControllerConfig):
        import tsid
        self.tsid = tsid
        self.cfg = cfg
        self.robot = tsid.RobotWrapper(robot.model, tsid.FIXED_BASE_SYSTEM, False)
        self.form = tsid.InverseDynamicsFormulationAccForce("tsid", self.robot, False)
        self.reference = SinusoidReference(None, cfg.sinusoid_amplitude, cfg.sinusoid_frequency,
                                           np.asarray(cfg.sinusoid_axis, float))
        nv = robot.nv
        lim = robot.limits
        self.ee = tsid.TaskSE3Equality("ee", self.robot, cfg.task_frame)
        self.ee.setKp(np.repeat([cfg.kp_position, cfg.kp_orientation], 3))
        self.ee.setKd(np.repeat([cfg.kd_position, cfg.kd_orientation], 3))
        self.ee.useLocalFrame(False)
        self.posture = tsid.TaskJointPosture("posture", self.robot)
        self.posture.setKp(cfg.posture_kp * np.ones(nv))
        self.posture.setKd(cfg.posture_kd * np.ones(nv))
        self.bounds = tsid.TaskJointPosVelAccBounds("bounds", self.robot, cfg.joint_limit_dt, False)
        self.bounds.setPositionBounds(lim.q_min + cfg.joint_limit_margin,
                                      lim.q_max - cfg.joint_limit_margin)
        self.bounds.setVelocityBounds(np.array(lim.qd_max))
        self.bounds.setAccelerationBounds(1e4 * np.ones(nv))
        self.actuation = tsid.TaskActuationBounds("actuation", self.robot)
        self.actuation.setBounds(-np.array(lim.tau_max), np.array(lim.tau_max))
        self.solver = tsid.SolverHQuadProgFast("qp solver")
        self._started = False
        self.failures = 0

    def _start(self, q, qd):
        tsid, cfg = self.tsid, self.cfg
        self.form.computeProblemData(0.0, q, qd)
        data = self.form.data()
        H = self.robot.framePosition(data, self.robot.model().getFrameId(cfg.task_frame))
        self.reference.initialise(H.translation, H.rotation)
        self.ee_sample = tsid.TrajectorySample(12, 6)
        post = tsid.TrajectoryEuclidianConstant("posture", np.array(q, float)).computeNext()
        self.posture.setReference(post)
        self.form.addMotionTask(self.ee, cfg.weight_position, 1, 0.0)
        self.form.addMotionTask(self.posture, cfg.posture_weight, 1, 0.0)
        self.form.addMotionTask(self.bounds, 1.0, 0, 0.0)
        self.form.addActuationTask(self.actuation, 1.0, 0, 0.0)
        self.solver.resize(self.form.nVar, self.form.nEq, self.form.nIn)
        self._started = True

    def tick(self, t, q, qd, obstacle):
        if not self._started:
            self._start(q, qd)
        ref = self.reference.at(t)
        s = self.ee_sample
        s.value(np.concatenate([ref.position, ref.rotation.flatten("F")]))
        s.derivative(np.concatenate([ref.velocity, ref.angular_velocity]))
        s.second_derivative(np.concatenate([ref.acceleration, ref.angular_acceleration]))
        self.ee.setReference(s)
        hqp = self.form.computeProblemData(t, q, qd)
        out = self.solver.solve(hqp)
        if out.status != 0:
            self.failures += 1
            return None
        return np.asarray(self.form.getActuatorForces(out))


_TSID_PROBE = """
import sys, numpy as np, pinocchio as pin, tsid
robot = tsid.RobotWrapper(pin.buildModelFromUrdf(sys.argv[1]), tsid.FIXED_BASE_SYSTEM, False)
form = tsid.InverseDynamicsFormulationAccForce("probe", robot, False)
form.computeProblemData(0.0, np.zeros(robot.nq), np.zeros(robot.nv))
print(tsid.__file__)
"""


def tsid_available(python: str | None = None) -> str:
    """'' if TSID builds a robot and a formulation under ``python`` (default: this interpreter),
    else the error. Probed in a subprocess: the known failure is a MemoryError or an abort
    ("free(): invalid pointer") inside the binding, which would take this process down."""
    from smooth_constraint_control.contract.paths import default_urdf
    try:
        out = subprocess.run([python or sys.executable, "-c", _TSID_PROBE, str(default_urdf())],
                             capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"{type(exc).__name__}: {exc}"
    if out.returncode != 0:
        err = out.stderr.strip().splitlines()
        return f"exit {out.returncode}: {err[-1] if err else '(no message)'}"
    return ""


class OursVariant:
    """Ours with one change, on the same states: ``ours:osqp`` (``qp_solver: osqp``),
    ``ours:numpy`` (the NumPy reference path, ``compiled=False``), ``ours:no_obstacle`` (no
    obstacle rows: the E2 problem TSID's formulation solves)."""

    def __init__(self, name: str, robot, cfg: ControllerConfig, obstacles, limits,
                 compiled: bool | None = None):
        self.name = name
        self.ctrl = WholeBodyController(robot, cfg, compiled=compiled)
        self.ctrl.report_active = False      # as the node runs it (runtime.py)
        self.obstacles = obstacles if cfg.obstacle_ids else {}
        self.limits = limits
        self.failures = 0

    def tick(self, t, q, qd, _obs):
        res = self.ctrl.tick(t, q, qd, self.obstacles, self.limits)
        self.failures += res.fallback != "none"
        return res.tau


def our_variants(robot, cfg: ControllerConfig, obstacles, limits) -> list[OursVariant]:
    """ours:osqp, ours:numpy (only when the default path is the compiled one), ours:no_obstacle."""
    out = [OursVariant("ours:osqp", robot, cfg.replace(qp_solver="osqp"), obstacles, limits)]
    if WholeBodyController(robot, cfg).compiled is not None:
        out.append(OursVariant("ours:numpy", robot, cfg, obstacles, limits, compiled=False))
    out.append(OursVariant("ours:no_obstacle", robot, cfg.replace(obstacle_ids=(), obstacle_radii=()),
                           obstacles, limits))
    return out


def make_peers(robot, cfg, radius: float, with_tsid: bool) -> tuple[list, dict]:
    """The peers that can run here, and {name: why not} for those that cannot."""
    import qpsolvers
    peers, missing = [], {}
    for s in QPSOLVERS:
        if s in qpsolvers.available_solvers:
            peers.append(QpsolversPeer(PeerProblem(robot, cfg, radius), s))
        else:
            missing[f"qpsolvers:{s}"] = "back end not installed"
    why = tsid_available() if with_tsid else "not requested"
    if why:
        missing["tsid_solver"] = missing["tsid"] = why
    else:
        peers.append(TsidSolverPeer(PeerProblem(robot, cfg, radius)))
        peers.append(TsidPeer(robot, cfg))
    return peers, missing


def closed_loop_states(robot, cfg, obstacles, limits, n: int) -> list[tuple]:
    """[(t, q, q̇, τ_ours)] of n ticks of ours in closed loop with Pinocchio's ABA (1 ms)."""
    ctrl = WholeBodyController(robot, cfg)
    m, d = robot.model, robot.model.createData()
    q, qd = Q0.copy(), np.zeros(robot.nv)
    out = []
    for k in range(n):
        t = k * 1e-3
        tau = ctrl.tick(t, q, qd, obstacles, limits).tau
        out.append((t, q.copy(), qd.copy(), tau.copy()))
        qdd = pin.aba(m, d, q, qd, tau)
        qd = qd + 1e-3 * qdd
        q = q + 1e-3 * qd
    return out


def compare(repetitions: int = 3000, with_tsid: bool = True, warmup: int = 20,
            block: int = 50) -> dict:
    """Ours and every peer on the same closed-loop states (see the module doc), in blocks of
    ``block`` consecutive ticks per controller, the controllers taking turns block after block
    (rotating order): each one runs warm, as alone, and a load change hits them all alike."""
    robot = load_robot_model()
    cfg = e2_config(robot)
    obstacles = e2_obstacle(robot)
    obs = obstacles["obstacle_1"]
    limits = {"contact_normal": 50.0, "contact_total": 50.0}
    states = closed_loop_states(robot, cfg, obstacles, limits, repetitions + warmup)
    ours = WholeBodyController(robot, cfg)
    ours.report_active = False      # as the node runs it (runtime.py): no peer reports one either
    peers, missing = make_peers(robot, cfg, obs.radius, with_tsid)
    peers[:0] = our_variants(robot, cfg, obstacles, limits)
    names = ["ours"] + [p.name for p in peers]
    times = {n: [] for n in names}
    cpu = {n: [] for n in names}
    dtau = {p.name: [] for p in peers}
    fallbacks = 0

    def ours_tick(t, q, qd, _obs):
        nonlocal fallbacks
        res = ours.tick(t, q, qd, obstacles, limits)
        fallbacks += res.fallback != "none"
        return res.tau

    calls = [("ours", ours_tick)] + [(p.name, p.tick) for p in peers]
    for i, start in enumerate(range(0, len(states), block)):
        order = calls[i % len(calls):] + calls[:i % len(calls)]
        for name, tick in order:
            for k in range(start, min(start + block, len(states))):
                t, q, qd, tau_ours = states[k]
                c0 = time.thread_time()
                t0 = time.perf_counter()
                tau = tick(t, q, qd, obs)
                dt = time.perf_counter() - t0
                dc = time.thread_time() - c0
                if k < warmup:
                    continue
                times[name].append(dt)
                cpu[name].append(dc)
                if name != "ours" and tau is not None:
                    dtau[name].append(float(np.max(np.abs(tau - tau_ours))))
    out = {"repetitions": repetitions, "problem": "E2 motion tick (see benchmarks/peers.py)",
           "block": block, "machine": machine(),
           # which path "ours" is (an interpreter without numba runs the NumPy reference)
           "ours_path": "compiled" if ours.compiled is not None else "NumPy",
           "ours_native_daqp": ours.solver.native is not None,
           "ours_fallbacks": int(fallbacks), "missing": missing, "peers": {}}
    out["ours"] = stats(times["ours"])
    out["ours"]["cpu"] = stats(cpu["ours"])
    for p in peers:
        s = stats(times[p.name])
        c = stats(cpu[p.name])
        dt_ = np.array(dtau[p.name]) if dtau[p.name] else np.array([np.nan])
        out["peers"][p.name] = {**s, "cpu": c, "failures": p.failures,
                                "ratio_ours_over_peer": ratio(out["ours"], s),
                                "ratio_ours_over_peer_cpu": ratio(out["ours"]["cpu"], c),
                                "max_abs_dtau": float(np.max(dt_)),
                                "median_abs_dtau": float(np.median(dt_))}
    return out


def compare_in(python: str, repetitions: int) -> dict:
    """:func:`compare` run by another interpreter (a venv where tsid works), with this repo on
    its path; its JSON output, or {'error': ...}."""
    repo = Path(__file__).resolve().parent.parent
    env = dict(os.environ, PYTHONPATH=str(repo) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    try:
        out = subprocess.run([python, str(Path(__file__).resolve()), "--json", "--repetitions",
                              str(repetitions)], capture_output=True, text=True, env=env,
                             timeout=600 + repetitions * 0.1)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return {"error": f"{python}: {exc}"}
    if out.returncode != 0:
        return {"error": f"{python} exited {out.returncode}: {out.stderr.strip()[-2000:]}"}
    res = json.loads(out.stdout)
    res["python"] = python
    return res


def table(res: dict) -> str:
    lines = ["| controller | median / p99 µs (wall) | median µs (CPU) | ours/peer median (wall) "
             "| ours/peer p99 (wall) | ours/peer median (CPU) | max abs dtau vs ours [N m] | failures |",
             "|---|---|---|---|---|---|---|---|"]
    o = res["ours"]
    path = res.get("ours_path", "?") + (" path, DAQP's C call" if res.get("ours_native_daqp") else " path")
    lines.append(f"| ours (whole_body_controller, daqp; {path}) | {o['median_us']:.1f} / {o['p99_us']:.1f} | "
                 f"{o['cpu']['median_us']:.1f} | 1 | 1 | 1 | 0 | {res['ours_fallbacks']} |")
    for name, s in res["peers"].items():
        r, rc = s["ratio_ours_over_peer"], s["ratio_ours_over_peer_cpu"]
        lines.append(f"| {name} | {s['median_us']:.1f} / {s['p99_us']:.1f} | {s['cpu']['median_us']:.1f} "
                     f"| {r['median']:.2f} | {r['p99']:.2f} | {rc['median']:.2f} | "
                     f"{s['max_abs_dtau']:.2g} | {s['failures']} |")
    for name, why in res.get("missing", {}).items():
        lines.append(f"| {name} | - | - | - | - | - | - | not run: {why.splitlines()[0][:160]} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repetitions", type=int, default=3000, help="timed ticks")
    ap.add_argument("--json", action="store_true", help="print the numbers as JSON")
    ap.add_argument("--no-tsid", action="store_true", help="leave the TSID peers out")
    ap.add_argument("--tsid-python", default=None,
                    help="run the comparison under this interpreter (a venv with tsid)")
    args = ap.parse_args(argv)
    if args.tsid_python:
        res = compare_in(args.tsid_python, args.repetitions)
        if "error" in res:
            print(res["error"], file=sys.stderr)
            return 1
    else:
        res = compare(args.repetitions, with_tsid=not args.no_tsid)
    if args.json:
        print(json.dumps(res))
    else:
        print(table(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
