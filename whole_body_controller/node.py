"""The ``whole_body_controller`` node: /joint_states -> torque QP (eq. 10) -> /effort_controller/commands.

Thin ROS wrapper around :class:`whole_body_controller.runtime.ControllerRuntime` (no maths here):
it converts messages, calls the core, publishes. Exactly one command per ``/joint_states``
message, labelled with that state's stamp (``command_msgs.command_to_msg``), in arrival order.

Lockstep (docs/lockstep_protocol.md, parameter ``lockstep``): a state stamped t_k is buffered
until, for every smoothed topic the controller uses, a message stamped at the MPC step
floor(t_k/T)·T or later is held (obstacles when ``obstacle_ids`` is not empty; force limits in
force mode; radii once a radii message has been seen or with ``lockstep_wait_radii``). If they do
not arrive within ``lockstep_timeout`` seconds of wall time, the state is answered with what is
held (stale bounds -> the conservative behaviour of ``bound_inputs``) and an ERROR diagnostic.

Bad input never stops the node: a bad ``/joint_states`` (missing names, wrong lengths, NaN/inf) is
answered with the safe command (damped gravity hold at the last good state, rate limited);
extra names are ignored and reordered names are mapped by name (WARN); bad smoothed messages are
ignored (last good value kept). Every case is logged (throttled per kind) and shown in
``/whole_body_controller/diagnostics``.
"""

from __future__ import annotations

import math
import re
import sys
import time
from collections import deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from smooth_constraint_control.contract.bound_msgs import (MessageError, smoothed_force_from_msg,
                                                  smoothed_obstacles_from_msg, time_from_msg)
from smooth_constraint_control.contract.command_msgs import command_to_msg
from smooth_constraint_control.node_support.lifecycle import Param, declare_parameters, run_node
from smooth_constraint_control.models.robot_model import load_robot_model

from .bound_inputs import ERROR, OK, WARN, Issue
from .runtime import _NODE_ONLY, ControllerRuntime, config_from_mapping, core_config

PARAMS = [
    Param("robot_description_file", "", "URDF path; empty = the package's KUKA LWR 4+", read_only=True),
    Param("task_mode", "motion", "'motion' (E2: frame tracks the sinusoid) or 'force' (E1: push "
          "with force_reference along the contact normal, hold tangential position)"),
    Param("task_frame", "tool_tip", "frame of the position/orientation task", read_only=True),
    Param("dt", 0.001, "control step [s]", min=1e-5, max=1.0),
    Param("joint_limit_dt", 0.1, "constraint time step δt_c of eq. 4-5 [s] (> dt, §III.C)", min=1e-5, max=10.0),
    Param("obstacle_dt", 0.05, "constraint time step δt_c of eq. 8 [s] (> dt, §III.C)", min=1e-5, max=10.0),
    Param("joint_limit_margin", 0.04, "margin inside the URDF position limits [rad]", min=0.0, max=1.0),
    Param("kp_position", 400.0, "K_p of the position task [1/s²]", min=0.0),
    Param("kd_position", 40.0, "K_d of the position task [1/s]", min=0.0),
    Param("max_position_error", 0.02, "saturation of the position error in the PD [m] (0 = none): "
          "after a long blocked stretch the task comes back at K_p e_max, not at K_p e", min=0.0),
    Param("kp_orientation", 400.0, "K_p of the orientation task [1/s²]", min=0.0),
    Param("kd_orientation", 40.0, "K_d of the orientation task [1/s]", min=0.0),
    Param("weight_position", 1.0, "Q: weight of the position task (eq. 10)", min=0.0),
    Param("weight_orientation", 1.0, "Q: weight of the orientation task (eq. 10)", min=0.0),
    Param("weight_force", 1.0, "Q: weight of the contact force task (eq. 10)", min=0.0),
    Param("posture_kp", 10.0, "K_p of the posture task [1/s²]", min=0.0),
    Param("posture_kd", 6.0, "K_d of the posture task [1/s]", min=0.0),
    Param("posture_weight", 0.001, "weight of the posture task", min=0.0),
    Param("min_jerk_weight", 0.001, "W of the min-jerk term W‖q̈ - q̈_prev‖² (§IV.A)", min=0.0),
    Param("regularization", 1e-06, "R of ‖χ‖²_R (eq. 10)", min=1e-15),
    Param("sinusoid_centre", [0.0], "centre c of the E2 sinusoid [m], 3 values; [0.0] (one value) = "
          "the task frame position at the first state"),
    Param("sinusoid_amplitude", 0.15, "amplitude A of the E2 sinusoid [m]", min=0.0),
    Param("sinusoid_frequency", 0.25, "frequency f of the E2 sinusoid [Hz]", min=0.0),
    Param("sinusoid_axis", [0.0, 1.0, 0.0], "direction e of the E2 sinusoid (world)"),
    Param("force_reference", 20.0, "F_ref [N]: normal contact force on the robot in force mode"),
    Param("contact_frames", ["tool_tip"], "contact frames (one 3-D force each)", read_only=True),
    Param("contact_normals", [0.0, 0.0, 1.0], "outward surface normal n per contact (world), "
          "3 values per contact frame", read_only=True),
    Param("force_bound_ids", ["contact_normal"], "smoothed force-limit id bounding each contact's "
          "normal force (eq. 9/12)", read_only=True),
    Param("contact_directions", "normal", "rigid-contact directions: 'normal' (frictionless) or "
          "'all'", read_only=True),
    Param("coupled_bound_matrix", [0.0], "coupled bound C (rows × contacts, flattened), "
          "Σ_i C_ri f_i ≤ f̄_r; [0.0] with no coupled_bound_ids = none", read_only=True),
    Param("coupled_bound_ids", [""], "bound id of each coupled row; [''] = none", read_only=True),
    Param("obstacle_ids", ["obstacle_1"], "sphere obstacle ids; [''] = none (E1)", read_only=True),
    Param("obstacle_radii", [0.05], "raw radius of each obstacle id [m]", read_only=True),
    Param("safety_distance", 0.01, "d_safe of eq. 8 [m]", min=0.0),
    Param("obstacle_activation_distance", 0.2, "broadphase: pairs farther than this are not "
          "computed (inactive rows) [m]", min=0.0),
    Param("slack_weight", 1000000.0, "weight of the slack in the relaxed QP (fallback 1)", min=1e-6),
    Param("safe_damping", 5.0, "D of the safe command g(q) - D q̇ [N m s/rad]", min=0.0),
    Param("safe_torque_rate", 1000.0, "torque-rate limit of the safe command [N m/s]", min=1e-6),
    Param("qp_solver", "daqp", "QP solver of the tick: daqp (dual active set, exact) or osqp (ADMM, "
          "warm-started); docs/bench.md"),
    Param("eps_abs", 1e-06, "OSQP absolute tolerance (qp_solver osqp)", min=1e-12, max=1.0),
    Param("eps_rel", 1e-06, "OSQP relative tolerance (qp_solver osqp)", min=0.0, max=1.0),
    Param("max_iter", 4000, "OSQP maximum iterations (qp_solver osqp)", min=1),
    Param("polishing", True, "OSQP solution polishing (exact active-set solution; qp_solver osqp)"),
    Param("lockstep", True, "wait for the smoothed bounds of the current MPC step before answering"),
    Param("lockstep_wait_radii", False, "in lockstep also wait for /constraints/smoothed_obstacle_radii "
          "(automatic once one was received)"),
    Param("mpc_step", 0.01, "MPC step T of the smoother [s] (lockstep)", min=1e-5),
    Param("lockstep_timeout", 0.5, "wall time to wait for smoothed bounds before answering "
          "with what is held [s]", min=1e-3),
    Param("bound_timeout", 0.1, "smoothed bounds older than this (sim time) are stale [s]", min=1e-4),
    Param("future_tolerance", 0.05, "smoothed stamps later than the state by more are refused [s]", min=0.0),
    Param("stale_inflation", 0.05, "radius inflation of a stale obstacle [m]", min=0.0),
    Param("diagnostics_every", 10, "publish diagnostics every N ticks (and on new issues)", min=1),
    Param("log_throttle", 1.0, "minimum wall time between two logs of the same kind [s]", min=0.0),
]

_STRUCTURAL = {p.name for p in PARAMS if p.read_only} | {"task_mode", "dt", "qp_solver", "eps_abs", "eps_rel",
                                                          "max_iter", "polishing",
                                                          "obstacle_activation_distance"}
_LEVEL_BYTES = {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN, ERROR: DiagnosticStatus.ERROR}


def _reliable(depth: int = 1000) -> QoSProfile:
    """Reliable, KEEP_LAST 1000 (1 s of 1 kHz commands for a lagging recorder, as the sim's)."""
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)


class WholeBodyControllerNode(Node):
    def __init__(self, **node_kwargs) -> None:
        """``node_kwargs`` go to rclpy's Node (e.g. ``context=`` for an in-process test)."""
        super().__init__("whole_body_controller", **node_kwargs)
        if "use_sim_time" not in getattr(self, "_parameter_overrides", {}):
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        self.params = declare_parameters(self, PARAMS)
        p = self.params
        urdf = p["robot_description_file"] or None
        cfg = core_config(p)
        frames = [cfg.task_frame, *cfg.contact_frames]
        self.robot = load_robot_model(urdf, required_frames=frames)
        self.runtime = ControllerRuntime(self.robot, cfg, p["bound_timeout"], p["future_tolerance"],
                                         p["stale_inflation"])
        self.joint_names = self.robot.joint_names
        self._pending: deque = deque()   # (stamp, q, qd, issues, bad_reason, wall time)
        self._stamp = {"obstacles": -math.inf, "force": -math.inf, "radii": -math.inf}
        self._radii_seen = False
        self._msg_issues: list[Issue] = []
        self._last_log: dict[str, float] = {}
        self._last_published_keys: tuple = ()
        self._tick_count = 0
        self._window = []  # TickResults since the last diagnostics
        self._measured_force = math.nan
        self.add_on_set_parameters_callback(self._on_set_parameters)
        qos = _reliable()
        self.pub_cmd = self.create_publisher(Float64MultiArray, "/effort_controller/commands", qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/whole_body_controller/diagnostics", qos)
        self.create_subscription(JointState, "/joint_states", self._on_joint_state, qos)
        self.create_subscription(WrenchStamped, "/contact_wrench", self._on_wrench, qos)
        self.create_subscription(MultiDOFJointTrajectory, "/constraints/smoothed_obstacles",
                                 self._on_obstacles, qos)
        self.create_subscription(JointTrajectory, "/constraints/smoothed_obstacle_radii",
                                 self._on_radii, qos)
        self.create_subscription(JointTrajectory, "/constraints/smoothed_force_limits",
                                 self._on_force_limits, qos)
        self.create_timer(0.02, self._on_watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"whole_body_controller: {self.robot.name} ({len(self.joint_names)} joints), mode "
            f"{cfg.task_mode}, frame {cfg.task_frame}, obstacles {cfg.obstacle_ids}, "
            f"lockstep {p['lockstep']}")

    # -- parameters --------------------------------------------------------------------------------
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        values = dict(self.params)
        for prm in params:
            if prm.name == "use_sim_time":
                continue
            if prm.name not in values:
                return SetParametersResult(successful=False, reason=f"unknown parameter '{prm.name}'")
            if prm.name in _STRUCTURAL:
                return SetParametersResult(successful=False, reason=f"'{prm.name}' is fixed at start-up")
            values[prm.name] = prm.value
        for name in ("mpc_step", "lockstep_timeout", "bound_timeout"):
            if not (isinstance(values[name], float) and math.isfinite(values[name]) and values[name] > 0):
                return SetParametersResult(successful=False, reason=f"{name} must be a float > 0")
        if not (isinstance(values["diagnostics_every"], int) and values["diagnostics_every"] >= 1):
            return SetParametersResult(successful=False, reason="diagnostics_every must be an int >= 1")
        try:
            trial = core_config(values)
            trial.validate()
            changes = {k: getattr(trial, k) for k in trial.__dict__
                       if getattr(trial, k) != getattr(self.runtime.config, k)}
            self.runtime.controller.set_gains(**changes)
        except (ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        b = self.runtime.bounds
        b.timeout, b.future_tolerance = values["bound_timeout"], values["future_tolerance"]
        b.stale_inflation = values["stale_inflation"]
        self.params = values
        return SetParametersResult(successful=True)

    # -- logging -----------------------------------------------------------------------------------
    def _log(self, issue: Issue) -> None:
        now = time.monotonic()
        if now - self._last_log.get(issue.key + str(issue.level), -math.inf) < self.params["log_throttle"]:
            return
        self._last_log[issue.key + str(issue.level)] = now
        if issue.level >= ERROR:
            self.get_logger().error(issue.message)
        else:
            self.get_logger().warning(issue.message)

    def _note(self, issues: list[Issue]) -> None:
        for i in issues:
            self._log(i)
        self._msg_issues.extend(issues)

    # -- inputs ------------------------------------------------------------------------------------
    def _parse_state(self, msg: JointState):
        """(q, qd, issues, bad_reason) in URDF joint order."""
        issues = []
        names = list(msg.name)
        n = len(names)
        if len(msg.position) != n or len(msg.velocity) != n or (len(msg.effort) not in (0, n)):
            return None, None, issues, (f"joint_states: {n} names, {len(msg.position)} positions, "
                                        f"{len(msg.velocity)} velocities, {len(msg.effort)} efforts")
        if len(set(names)) != n:
            return None, None, issues, "joint_states: duplicate joint names"
        missing = [j for j in self.joint_names if j not in names]
        if missing:
            return None, None, issues, f"joint_states: missing joints {missing}"
        extra = [j for j in names if j not in self.joint_names]
        if extra:
            issues.append(Issue(WARN, "joint_states_extra", f"joint_states: extra joints {extra} ignored"))
        idx = [names.index(j) for j in self.joint_names]
        if idx != list(range(len(self.joint_names))):
            issues.append(Issue(WARN, "joint_states_order", "joint_states: names not in URDF order; "
                                                            "mapped by name"))
        q = np.asarray(msg.position, float)[idx]
        qd = np.asarray(msg.velocity, float)[idx]
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            return None, None, issues, "joint_states: NaN or inf in position/velocity"
        return q, qd, issues, ""

    def _on_joint_state(self, msg: JointState) -> None:
        stamp = time_from_msg(msg.header.stamp)
        q, qd, issues, bad = self._parse_state(msg)
        if bad:
            issues.append(Issue(ERROR, "joint_states", bad + "; safe command"))
        self._note([i for i in issues])
        self._pending.append((stamp, q, qd, issues, bad, time.monotonic()))
        self._answer()

    def _on_wrench(self, msg: WrenchStamped) -> None:
        f = msg.wrench.force
        v = np.array([f.x, f.y, f.z])
        if not np.all(np.isfinite(v)):
            self._note([Issue(WARN, "contact_wrench", "contact_wrench: NaN or inf; ignored")])
            return
        if msg.header.frame_id not in ("world", ""):
            self._note([Issue(WARN, "contact_wrench",
                              f"contact_wrench: frame '{msg.header.frame_id}' is not 'world'; ignored")])
            return
        n = self.runtime.config.normals()[0] if self.runtime.config.contact_frames else np.array([0, 0, 1.0])
        self._measured_force = float(v @ (n / np.linalg.norm(n)))

    def _on_obstacles(self, msg: MultiDOFJointTrajectory) -> None:
        try:
            s = smoothed_obstacles_from_msg(msg)
        except MessageError as exc:
            self._note([Issue(WARN, "smoothed_obstacles", f"{exc}; ignored")])
            return
        issues = self.runtime.set_obstacles(s)
        if self.runtime.bounds.obstacles is s:
            self._stamp["obstacles"] = s.stamp
        self._note(issues)
        self._answer()

    def _on_radii(self, msg: JointTrajectory) -> None:
        try:
            s = smoothed_force_from_msg(msg)
        except MessageError as exc:
            self._note([Issue(WARN, "smoothed_obstacle_radii", f"radii: {exc}; ignored")])
            return
        issues = self.runtime.set_radii(s)
        if self.runtime.bounds.radii is s:
            self._stamp["radii"] = s.stamp
            self._radii_seen = True
        self._note(issues)
        self._answer()

    def _on_force_limits(self, msg: JointTrajectory) -> None:
        try:
            s = smoothed_force_from_msg(msg)
        except MessageError as exc:
            self._note([Issue(WARN, "smoothed_force_limits", f"{exc}; ignored")])
            return
        issues = self.runtime.set_force_limits(s)
        if self.runtime.bounds.force is s:
            self._stamp["force"] = s.stamp
        self._note(issues)
        self._answer()

    # -- lockstep ----------------------------------------------------------------------------------
    def _ready(self, stamp: float) -> bool:
        if not self.params["lockstep"]:
            return True
        T = self.params["mpc_step"]
        step = math.floor(stamp / T + 1e-6) * T - 1e-6
        need = []
        if self.runtime.uses_obstacles:
            need.append("obstacles")
            if self._radii_seen or self.params["lockstep_wait_radii"]:
                need.append("radii")
        if self.runtime.uses_force_limits:
            need.append("force")
        return all(self._stamp[k] >= step for k in need)

    def _answer(self, force: bool = False) -> None:
        while self._pending:
            stamp, q, qd, issues, bad, _ = self._pending[0]
            if not bad and not force and not self._ready(stamp):
                return
            self._pending.popleft()
            if force:
                issues = issues + [Issue(ERROR, "lockstep", "lockstep: smoothed bounds of this MPC "
                                         "step did not arrive in time; answered with what is held")]
                self._log(issues[-1])
            if bad:
                result = self.runtime.safe_command(bad)
            else:
                result, tick_issues = self.runtime.tick(stamp, q, qd)
                for i in tick_issues:
                    self._log(i)
                issues = issues + tick_issues
            tau = np.asarray(result.tau, float)
            if tau.shape != (len(self.joint_names),) or not np.all(np.isfinite(tau)):
                tau = np.zeros(len(self.joint_names))  # unreachable: the core always returns finite τ
            self.pub_cmd.publish(command_to_msg(tau, stamp))
            self._diagnostics(stamp, result, issues + self._msg_issues)
            self._msg_issues = []

    def _on_watchdog(self) -> None:
        if self._pending and time.monotonic() - self._pending[0][5] > self.params["lockstep_timeout"]:
            self._answer(force=True)

    # -- diagnostics -------------------------------------------------------------------------------
    def _diagnostics(self, stamp: float, result, issues: list[Issue]) -> None:
        self._tick_count += 1
        self._window.append(result)
        level = max((i.level for i in issues), default=OK)
        keys = tuple(sorted({(i.key, i.level, re.sub(r"\d+(\.\d+)?", "#", i.message)) for i in issues}))
        new_issue = level > OK and keys != self._last_published_keys
        if self._tick_count % self.params["diagnostics_every"] and not new_issue:
            return
        self._last_published_keys = keys
        w = self._window
        self._window = []
        c = self.runtime.controller.counters
        values = {
            "stamp": f"{stamp:.6f}",
            "status": result.status,
            "fallback": result.fallback,
            "solve_time_us": f"{result.solve_time * 1e6:.1f}",
            "solve_time_max_us": f"{max(r.solve_time for r in w) * 1e6:.1f}",
            "tick_time_max_us": f"{max(r.tick_time for r in w) * 1e6:.1f}",
            "iterations": str(result.iterations),
            "slack_max": f"{max(r.slack_max for r in w):.3e}",
            "active": ",".join(self.runtime.controller.last_active_set()),
            "ticks": str(c.ticks), "hard_failures": str(c.hard_failures),
            "slack_used": str(c.slack_used), "safe_commands": str(c.safe_commands),
            "measured_normal_force": f"{self._measured_force:.3f}",
        }
        for oid, d in result.min_distance.items():
            values[f"min_distance[{oid}]"] = f"{d:.5f}"
        if result.forces is not None and len(result.forces):
            values["qp_contact_force"] = ",".join(f"{x:.3f}" for x in result.forces.ravel())
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        st = DiagnosticStatus(level=_LEVEL_BYTES[level], name="whole_body_controller",
                              hardware_id=self.robot.name,
                              message="; ".join(dict.fromkeys(i.message for i in issues)) or "ok")
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg.status = [st]
        self.pub_diag.publish(msg)


def main(args=None) -> int:
    return run_node(WholeBodyControllerNode, args)


if __name__ == "__main__":
    sys.exit(main())
