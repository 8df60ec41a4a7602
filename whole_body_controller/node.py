"""The ``whole_body_controller`` node: /joint_states -> torque QP (eq. 10) -> /effort_controller/commands.

A thin ROS adapter around :class:`whole_body_controller.runtime.ControllerRuntime`: it declares
the parameters of :class:`~.config.ControllerConfig` (``node_support.ConfigParameters``), converts
messages (:mod:`.messages`, ``contract.bound_msgs``), hands them to the runtime and publishes.
Exactly one command per ``/joint_states`` message (bytes that are no JointState at all are
ignored with a WARN: they carry no stamp to answer), labelled with that state's stamp
(``contract.command_msgs``), in arrival order; in lockstep the runtime's gate
(:mod:`.lockstep`) holds a state until the smoothed bounds of its MPC step are there.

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

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from smooth_constraint_control.contract import topics
from smooth_constraint_control.contract.bound_msgs import MessageError
from smooth_constraint_control.models.robot_model import scenario_robot_model
from smooth_constraint_control.node_support.bound_codecs import force_codec, obstacles_codec
from smooth_constraint_control.node_support.command_codec import CommandCodec
from smooth_constraint_control.node_support.graph import PublisherWatch
from smooth_constraint_control.node_support.state_codecs import JointStateCodec, WrenchCodec
from smooth_constraint_control.node_support.lifecycle import prioritised_spin, run_node
from smooth_constraint_control.node_support.parameters import ConfigParameters
from smooth_constraint_control.node_support.start_gate import ReadersGate

from .bound_inputs import ERROR, OK, WARN, Issue
from .config import ControllerConfig
from .messages import (diagnostics_msg, diagnostics_values, normal_force, normal_force_from_msg,
                       state_from_arrays, state_from_msg)
from .runtime import ControllerRuntime


#: real time: the controller keeps the newest this many /joint_states (and /contact_wrench)
REALTIME_STATE_DEPTH = 2
GRAPH_PERIOD = 1.0   # [s] wall time between two looks at who publishes what the controller consumes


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
        self.parameters = ConfigParameters(self, ControllerConfig, self._apply)
        cfg = self.parameters.config
        self.robot = scenario_robot_model(cfg.robot_spec(), "whole_body_controller", section="")
        self.runtime = ControllerRuntime(self.robot, cfg)
        self.joint_names = self.robot.joint_names
        self._limits = self.robot.limits        # (a property that builds them: read once)
        self._cmd_codec = CommandCodec(len(self.joint_names))   # the command as bytes
        self._msg_issues: list[Issue] = []
        self._last_log: dict[str, float] = {}
        self._last_published_keys: tuple = ()
        self._tick_count = 0
        self._window = []  # TickResults since the last diagnostics
        self._measured_force = math.nan
        qos = _reliable()
        self.pub_cmd = self.create_publisher(Float64MultiArray, topics.relative(topics.EFFORT_COMMANDS), qos)
        self.pub_diag = self.create_publisher(DiagnosticArray,
                                              topics.relative(topics.CONTROLLER_DIAGNOSTICS), qos)
        self._readers = ReadersGate(self, [self.pub_cmd, self.pub_diag])
        # the smoothed bounds are taken serialized and read by bound_codecs (what
        # *_from_msg(deserialize_message(...)) gives, without the 151-point message objects)
        self._codecs = {"obstacles": obstacles_codec(), "radii": force_codec(), "force": force_codec()}
        self._js_codec = JointStateCodec(self.joint_names)   # /joint_states of the URDF's names
        self._wrench_codec = WrenchCodec()
        # lockstep: every state is answered; real time: the newest two (KEEP_LAST 2): a
        # controller that fell behind answers the latest states rather than a queue of old ones
        # (measured: a backlog of /joint_states, taken in order, kept it seconds behind and its
        # smoothed bounds 1.9 s stale; the arm reached the velocity guard), and a state that
        # arrives with the next one (the sim's asynchronous publisher sends two at once) is
        # still answered, advanced to where the arm is (late_state) (KEEP_LAST 1: 99.67-99.98 %
        # of the states answered beside three CPU hogs, 4.6 s runs of e2_onto_tool; 2: 100 %)
        state_qos = qos if cfg.lockstep else _reliable(depth=REALTIME_STATE_DEPTH)
        subs = [self.create_subscription(kind, topics.relative(topic), callback, q, raw=raw)
                for kind, topic, callback, q, raw in (
                    (JointState, topics.JOINT_STATES, self._on_joint_state, state_qos, True),
                    (WrenchStamped, topics.CONTACT_WRENCH, self._on_wrench, state_qos, True),
                    (MultiDOFJointTrajectory, topics.SMOOTHED_OBSTACLES, self._on_obstacles, qos, True),
                    (JointTrajectory, topics.SMOOTHED_OBSTACLE_RADII, self._on_radii, qos, True),
                    (JointTrajectory, topics.SMOOTHED_FORCE_LIMITS, self._on_force_limits, qos, True))]
        self._watch = PublisherWatch(self, subs)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.02, self._on_watchdog, clock=steady)
        self.create_timer(GRAPH_PERIOD, self._on_graph, clock=steady)
        self.get_logger().info(
            f"whole_body_controller: {self.robot.name} ({len(self.joint_names)} joints), mode "
            f"{cfg.task_mode}, frame {self.config.task_frame}, obstacles {list(cfg.obstacle_ids)}, "
            f"lockstep {cfg.lockstep}, scenario {cfg.scenario_file or '(none)'}")

    @property
    def config(self) -> ControllerConfig:
        return self.runtime.config

    def _apply(self, config: ControllerConfig) -> None:
        """A live parameter change, checked like at start-up (ConfigParameters), applied here."""
        self.runtime.reconfigure(config)

    # -- logging -----------------------------------------------------------------------------------
    def _log(self, issue: Issue) -> None:
        now = time.monotonic()
        key = issue.key + str(issue.level)
        if now - self._last_log.get(key, -math.inf) < self.config.log_throttle:
            return
        self._last_log[key] = now
        if issue.level >= ERROR:
            self.get_logger().error(issue.message)
        else:
            self.get_logger().warning(issue.message)

    def _note(self, issues: list[Issue]) -> None:
        for i in issues:
            self._log(i)
        self._msg_issues.extend(issues)

    # -- inputs ------------------------------------------------------------------------------------
    def _deserialize(self, data: bytes, kind: type, key: str):
        """The message of raw bytes the codec did not read, or None (a WARN) if they are not one."""
        try:
            return deserialize_message(data, kind)
        except Exception as exc:  # noqa: BLE001 - undecodable bytes are ignored alike
            self._note([Issue(WARN, key, f"{key}: cannot deserialize {len(data)} bytes "
                                         f"({type(exc).__name__}); ignored")])
            return None

    def _on_joint_state(self, data: bytes) -> None:
        """/joint_states taken serialized: bytes of the sim's shape (the URDF's names in order)
        are read by the codec, any other message the general way (state_from_msg)."""
        arrived, limits, cfg = time.monotonic(), self._limits, self.config
        fast = self._js_codec.decode(data)
        if fast is not None:
            stamp, q, qd, _ = fast
            state = state_from_arrays(stamp, q, qd, self.joint_names, arrived, limits, cfg)
        else:
            msg = self._deserialize(data, JointState, "joint_states")
            if msg is None:
                return
            state = state_from_msg(msg, self.joint_names, arrived, limits, cfg)
        self._note(state.issues)
        self.runtime.receive(state)
        self._answer()

    def _on_wrench(self, data: bytes) -> None:
        """/contact_wrench taken serialized: the sim's shape (world frame) read by the codec,
        any other the general way (normal_force_from_msg)."""
        cfg = self.config
        normal = cfg.normals()[0] if cfg.contact_frames else np.array([0.0, 0.0, 1.0])
        fast = self._wrench_codec.decode(data)
        if fast is not None:
            force, issue = normal_force(fast[1], normal)
        else:
            msg = self._deserialize(data, WrenchStamped, "contact_wrench")
            if msg is None:
                return
            force, issue = normal_force_from_msg(msg, normal)
        if issue is not None:
            self._note([issue])
        else:
            self._measured_force = force

    def _on_smoothed(self, data: bytes, codec: str, setter, what: str) -> None:
        try:
            value = self._codecs[codec].decode(data)
        except MessageError as exc:
            self._note([Issue(WARN, what, f"{exc}; ignored")])
            return
        self._note(setter(value))
        self._answer()

    def _on_obstacles(self, data: bytes) -> None:
        self._on_smoothed(data, "obstacles", self.runtime.set_obstacles, "smoothed_obstacles")

    def _on_radii(self, data: bytes) -> None:
        self._on_smoothed(data, "radii", self.runtime.set_radii, "smoothed_obstacle_radii")

    def _on_force_limits(self, data: bytes) -> None:
        self._on_smoothed(data, "force", self.runtime.set_force_limits, "smoothed_force_limits")

    # -- answers -----------------------------------------------------------------------------------
    def _answer(self, force: bool = False) -> None:
        # real time: the answer's time by the node's clock (/clock under use_sim_time), so a
        # late state is answered where the arm is by then (late_state); lockstep: never late
        now = None if self.config.lockstep else self.get_clock().now().nanoseconds * 1e-9
        for state, result, issues in self.runtime.answers(force, now):
            # the first command waits until it reaches the sim and the recorder (start_gate), in
            # real time too (the sim's step 0 awaits it there as well): without it a real `ros2
            # launch` lost the recorder the first 18 commands of a run, and a real-time start
            # under a CPU hog lost the sim its first command (a 30 s startup_timeout hold)
            missing = self._readers.wait(self.config.gate)
            if missing:
                self.get_logger().warning(f"first command without all of its readers: {'; '.join(missing)}")
            for i in issues[len(state.issues):]:
                self._log(i)
            tau = np.asarray(result.tau, float)
            if tau.shape != (len(self.joint_names),) or not np.all(np.isfinite(tau)):
                tau = np.zeros(len(self.joint_names))  # unreachable: the core always returns finite τ
            self.pub_cmd.publish(self._cmd_codec.encode(tau, state.stamp))
            self._diagnostics(state.stamp, result, issues + self._msg_issues)
            self._msg_issues = []

    def _on_graph(self) -> None:
        """A second publisher on a topic the controller consumes: an ERROR in the diagnostics."""
        self._note([Issue(ERROR, "publishers", text) for text in self._watch.conflicts()])

    def _on_watchdog(self) -> None:
        if self.runtime.gate.overdue(time.monotonic(), self.config.lockstep_timeout):
            self._answer(force=True)

    # -- diagnostics -------------------------------------------------------------------------------
    def _diagnostics(self, stamp: float, result, issues: list[Issue]) -> None:
        self._tick_count += 1
        self._window.append(result)
        level = max((i.level for i in issues), default=OK)
        keys = tuple(sorted({(i.key, i.level, re.sub(r"\d+(\.\d+)?", "#", i.message)) for i in issues}))
        new_issue = level > OK and keys != self._last_published_keys
        if self._tick_count % self.config.diagnostics_every and not new_issue:
            return
        self._last_published_keys = keys
        window, self._window = self._window, []
        values = diagnostics_values(stamp, result, window, self.runtime.controller.counters,
                                    self.runtime.controller.last_active_set(), self._measured_force)
        message = "; ".join(dict.fromkeys(i.message for i in issues)) or "ok"
        self.pub_diag.publish(diagnostics_msg(self.get_clock().now().to_msg(), self.robot.name,
                                              level, message, values))


def _priority(node: WholeBodyControllerNode) -> int:
    """Real time: SCHED_FIFO ``thread_priority`` for the spin and the process's middleware
    threads (node_support.realtime), so that a busy host does not take the controller's CPU
    between a state and its command; in lockstep every state waits for its answer anyway."""
    return 0 if node.config.lockstep else node.config.thread_priority


def main(args=None) -> int:
    return run_node(WholeBodyControllerNode, args, "whole_body_controller",
                    prioritised_spin(_priority))


if __name__ == "__main__":
    sys.exit(main())
