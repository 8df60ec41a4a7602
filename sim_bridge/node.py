"""The `sim_bridge` node: the scenario's MuJoCo world (sim_bridge/world.py) on ROS topics, sim time.

Publishes (reliable, KEEP_LAST 1000; stamps = sim time; parameters: :class:`.config.SimBridgeConfig`):
``/clock`` (rosgraph_msgs/Clock), ``/joint_states`` (URDF joint names and order; position, velocity,
effort applied during the last step), ``/contact_wrench`` (geometry_msgs/WrenchStamped, force on the
robot, frame ``world``, torque about the tool point), ``/constraints/force_limit_preview`` and
``/constraints/obstacle_preview`` every MPC step T (the scenario's previews over [t_k, t_k + N_T]),
``/sim_bridge/diagnostics`` (diagnostic_msgs/DiagnosticArray: watchdog, rejected/stale commands, overruns),
``/robot_markers`` (visualization_msgs/MarkerArray, ``markers_rate`` Hz of sim time: the links'
collision shapes in ``world``, sim_bridge/link_shapes.py, so a viewer draws the arm from a bag).
Subscribes ``/effort_controller/commands`` (std_msgs/Float64MultiArray, parsed with
``command_msgs.command_from_msg``).

Modes (parameter ``mode``):

- ``lockstep`` (tests, experiments; docs/lockstep_protocol.md): before step 0 it waits (up to
  ``startup_timeout``) until the command topic has a publisher and ``/joint_states`` (and each
  preview with ids) a subscriber, or, with ``start_gate`` (system.description writes it), until
  the named nodes' endpoints are in the graph and matched (node_support.start_gate). Each step k publishes /clock, the previews on MPC steps,
  /contact_wrench and /joint_states stamped t_k, then waits for the command labelled t_k (or an
  unlabelled one; stale labels are dropped and counted) before ``mj_step``. The result depends on
  the command sequence only, not on CPU speed. No command within ``command_timeout`` (the first
  one: ``startup_timeout``) → watchdog: safe hold for the step; while engaged the sim runs paced at
  ``real_time_factor`` on the hold, and any valid command releases it.
- ``realtime`` (live demo): after the same wait for the peers and step 0 as in lockstep (the
  first command awaited up to ``startup_timeout``: no safe hold while the controller starts),
  free-running at dt / ``real_time_factor`` of wall clock; each step applies the latest valid command, or the safe hold when none came within ``command_timeout``;
  a step that ends after its deadline is an overrun (counted, in diagnostics, and the schedule
  restarts from now rather than catching up).

A command of the wrong length or with NaN/inf is rejected (throttled error, counted) and the safe
hold is used for that step. The node stops by itself at the scenario's end (exit 0, after
publishing the final state at t = duration) and on SIGINT.
"""

from __future__ import annotations

import math
import queue
import sys
import threading
import time
from dataclasses import replace

import numpy as np
from rclpy.duration import Duration
from rclpy.clock import Clock as RosClock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from smooth_constraint_control.contract import topics
from smooth_constraint_control.contract.bound_msgs import MessageError
from smooth_constraint_control.contract.command_msgs import check_command, command_label
from smooth_constraint_control.node_support.command_codec import CommandCodec
from smooth_constraint_control.node_support.graph import PublisherWatch
from smooth_constraint_control.node_support.lifecycle import (CallerSpin, StopSignals, run_node,
                                                               wait_for_acks)
from smooth_constraint_control.node_support.receive_loop import ReceiveLoop
from smooth_constraint_control.node_support.parameters import ConfigParameters
from smooth_constraint_control.node_support.start_gate import StartGate
from smooth_constraint_control.models.robot_model import scenario_robot_model

from .command_intake import Command, CommandIntake
from .config import SimBridgeConfig
from .link_shapes import LinkShapes
from .viewer import open_view
from .messages import ERROR, OK, WARN, diagnostics_msg
from .sim_loop import SimLoop
from .state_codec import RobotMarkersCodec, SimStateCodec
from .watchdog import Watchdog
from .scenario_source import sim_scenario
from .world import SimWorld, WorldSettings

COMMAND_TOPIC = topics.EFFORT_COMMANDS
STOP_ACK_TIMEOUT = 1.0   # [s] the last samples' delivery after a stop signal


def _qos() -> QoSProfile:
    """Reliable, KEEP_LAST 1000: the margin of a subscriber outside the lockstep (the recorder)
    that stalls on a loaded machine (docs/system.md)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


#: [wall s] how often a waiting sim says again what it waits for
WAIT_REPORT = 10.0


class SimBridgeNode(SimLoop, Node):
    """The simulation node. Its loop runs in a thread of its own (ROS callbacks in the caller's
    executor), or with ``own_thread=False`` in the caller's thread, :meth:`run_here`, executing
    the callbacks itself while it waits (its process and the container: no hand-over between two
    threads on the 1 ms path)."""

    def __init__(self, own_thread: bool = True, **node_kwargs) -> None:
        super().__init__("sim_bridge", **node_kwargs)
        self.parameters = ConfigParameters(self, SimBridgeConfig, self._apply)
        cfg = self.parameters.config
        robot = scenario_robot_model(cfg.robot_spec(), "sim_bridge", section="")
        scenario = sim_scenario(cfg, robot)
        cfg.check_step(scenario.dt)
        self.world = SimWorld(scenario, robot, WorldSettings(
            joint_damping=cfg.joint_damping, joint_friction=cfg.joint_friction,
            hold_damping=cfg.hold_damping))
        self.scenario = scenario
        self.player = self.world.player
        self.joint_names = list(robot.joint_names)

        qos = _qos()

        def pub(kind, topic):
            return self.create_publisher(kind, topics.relative(topic), qos)

        self._clock_pub = pub(Clock, topics.CLOCK)
        self._js_pub = pub(JointState, topics.JOINT_STATES)
        self._wrench_pub = pub(WrenchStamped, topics.CONTACT_WRENCH)
        self._force_pub = pub(JointTrajectory, topics.FORCE_LIMIT_PREVIEW)
        self._obst_pub = pub(MultiDOFJointTrajectory, topics.OBSTACLE_PREVIEW)
        self._state_pubs = {topics.CLOCK: self._clock_pub, topics.JOINT_STATES: self._js_pub,
                            topics.CONTACT_WRENCH: self._wrench_pub,
                            topics.FORCE_LIMIT_PREVIEW: self._force_pub,
                            topics.OBSTACLE_PREVIEW: self._obst_pub}
        self._codec = SimStateCodec(self.joint_names)   # the per-step messages as bytes
        self._codec.prepare(self.player)                 # the run's preview shapes, now
        self._diag_pub = pub(DiagnosticArray, topics.SIM_DIAGNOSTICS)
        self._links = LinkShapes(robot)
        if self._links.left_out:
            self.get_logger().warning(f"/robot_markers: no drawn form for "
                                      f"{', '.join(self._links.left_out)}: left out")
        self._links_codec = RobotMarkersCodec(self._links.shapes)
        self._markers_pub = pub(MarkerArray, topics.ROBOT_MARKERS)
        self._markers_every = self._every(cfg.markers_rate, scenario.dt)
        self._view = None
        if cfg.viewer:
            self._view, why = open_view(self.world.model, self.world.data)
            if self._view is None:
                self.get_logger().warning(f"viewer: {why}: the sim runs without it")
        self._cmd_codec = CommandCodec(len(self.joint_names))   # the controller's commands
        self._cmd_sub = self.create_subscription(Float64MultiArray, topics.relative(COMMAND_TOPIC),
                                                 self._on_command, qos, raw=True)
        self._watch = PublisherWatch(self, [self._cmd_sub])
        self._conflicts: list[str] = []
        self.create_timer(1.0, self._on_graph, clock=RosClock(clock_type=ClockType.STEADY_TIME))
        self._gate = self._start_gate()
        self.intake = CommandIntake(robot.limits.tau_max, robot.limits.qd_max,
                                    cfg.accept_unlabelled_commands, cfg.velocity_guard,
                                    cfg.command_reuse_steps)
        self._over_speed = ""

        self.overruns = 0
        self.exit_code = 0
        self.watchdog = Watchdog(cfg.command_timeout, time.monotonic())
        self._inbox: queue.Queue[Command] = queue.Queue()
        self._diag_every = max(1, round(cfg.diagnostics_period / scenario.dt))
        self.finished = threading.Event()
        self._stop = threading.Event()
        self._idle = time.sleep      # what the loop does while it waits [s]; run_here: spin
        self._thread = (threading.Thread(target=self._run, name="sim_bridge_loop", daemon=True)
                        if own_thread else None)
        self.get_logger().info(
            f"scenario '{scenario.name}' ({scenario.path}): "
            f"{'until stopped' if math.isinf(scenario.duration) else f'{scenario.n_steps} steps'}"
            f" of {scenario.dt} s, robot {robot.name} ({len(self.joint_names)} joints), mode "
            f"{self.config.mode}, obstacles {list(scenario.obstacle_ids)}, force bounds "
            f"{list(scenario.force_bound_ids)}")
        if self._thread is not None:
            self._thread.start()

    # -- ROS callbacks (short) -----------------------------------------------------------------------
    def _on_command(self, data: bytes) -> None:
        """A command taken serialized: the controller's labelled shape read by the codec, any
        other the general way (deserialized: command_from_msg); undecodable bytes are dropped."""
        got = self._cmd_codec.decode(data)
        if got is None:
            try:
                msg = deserialize_message(data, Float64MultiArray)
            except Exception as exc:  # noqa: BLE001 - undecodable bytes are dropped alike
                self.get_logger().warning(f"command of {len(data)} bytes not decodable "
                                          f"({type(exc).__name__}); dropped",
                                          throttle_duration_sec=1.0)
                return
            got = np.array(msg.data, dtype=float), command_label(msg)   # (command_from_msg)
        tau, stamp = got
        try:
            self._inbox.put(Command(check_command(tau, len(self.joint_names)), stamp, True))
        except MessageError as exc:
            self._inbox.put(Command(tau, stamp, False, str(exc)))

    def _on_graph(self) -> None:
        self._conflicts = self._watch.conflicts()
        for text in self._conflicts:
            self.get_logger().error(text, throttle_duration_sec=5.0)

    @property
    def config(self) -> SimBridgeConfig:
        return self.parameters.config

    def _apply(self, config: SimBridgeConfig) -> None:
        """A live parameter change (checked like at start-up by ConfigParameters)."""
        config.check_step(self.scenario.dt)
        self.watchdog.timeout = config.command_timeout
        self.world.settings = replace(self.world.settings, hold_damping=config.hold_damping)
        self.intake.accept_unlabelled = config.accept_unlabelled_commands
        self.intake.velocity_guard = config.velocity_guard
        self.intake.reuse_steps = config.command_reuse_steps
        self._diag_every = max(1, round(config.diagnostics_period / self.scenario.dt))

    def _run(self) -> None:
        try:
            if self.config.mode == "lockstep":
                self._run_lockstep()
            else:
                self._run_realtime()
            if not self._stop.is_set():
                self._publish_state(self.world.k, previews=False)  # the final state, t = duration
                self._on_graph()    # a second commander seen since the last look is in the summary
                self._publish_diagnostics(topics.SIM_FINISHED)
                self.get_logger().info(
                    f"scenario '{self.scenario.name}' finished at t = {self.world.t:.3f} s: "
                    f"{self._summary()}")
                for pub in (self._clock_pub, self._js_pub, self._wrench_pub, self._diag_pub):
                    pub.wait_for_all_acked(Duration(seconds=1.0))  # deliver the final state
        except Exception as exc:  # noqa: BLE001 - reported, and the process exits non-zero
            if not self._stop.is_set():   # stopping: the publishers may be gone already
                self.exit_code = 1
                self.get_logger().error(f"simulation loop failed: {type(exc).__name__}: {exc}")
        finally:
            self.finished.set()

    def _publish_state(self, k: int, previews: bool = True) -> None:
        pubs = self._state_pubs
        for topic, payload in self._codec.step(self.world, k, previews):
            pubs[topic].publish(payload)
        if self._markers_every and k % self._markers_every == 0:
            self._markers_pub.publish(self._links_codec.encode(
                self.player.t_ns(k), self._links.poses(self.world.state_views()[0])))

    @staticmethod
    def _every(rate: float, dt: float) -> int:
        """Steps between two samples at ``rate`` Hz of sim time (0: never), at least 1."""
        return max(1, round(1.0 / (rate * dt))) if rate > 0 else 0

    def _skipped(self, why: str) -> None:
        self.get_logger().warning(f"command not applied ({why}); counts {self.intake.counts()}",
                                  throttle_duration_sec=1.0)

    def _step(self, tau) -> None:
        """One world step; a command beyond the effort limits is clamped by MuJoCo's actuator
        range, and counted and reported here; a joint beyond the velocity guard gets the safe
        hold instead of the command (command_intake)."""
        self._over_speed = self.intake.over_speed(self.world.state_views()[1])
        if self._over_speed:
            self.get_logger().error(f"velocity guard: {self._over_speed}: safe hold "
                                    f"({self.intake.guard_steps} steps so far)",
                                    throttle_duration_sec=1.0)
            tau = None
        clamped = self.intake.clamped(tau)
        if clamped:
            self.get_logger().warning(f"command clamped to the effort limits "
                                      f"({self.intake.clamps} so far): {clamped}",
                                      throttle_duration_sec=1.0)
        self.world.step(tau)

    def _reject(self, cmd: Command) -> np.ndarray:
        self.get_logger().error(f"command rejected, safe hold for this step: {cmd.error}",
                                throttle_duration_sec=1.0)
        return cmd.tau  # SimWorld.step rejects it again, counts it and applies the hold

    def _start_gate(self) -> StartGate:
        """``start_gate``, or without one the default peers (a command publisher, a /joint_states
        subscriber, a subscriber of each preview with ids)."""
        if self.config.gate:
            return StartGate(self, [self._clock_pub, self._js_pub, self._wrench_pub,
                                    self._force_pub, self._obst_pub, self._diag_pub,
                                    self._markers_pub],
                             [self._cmd_sub], self.config.gate)
        defaults = {COMMAND_TOPIC: 1, topics.JOINT_STATES: 1}
        if self.scenario.obstacle_ids:
            defaults[topics.OBSTACLE_PREVIEW] = 1
        if self.scenario.force_bound_ids:
            defaults[topics.FORCE_LIMIT_PREVIEW] = 1
        return StartGate(self, [self._js_pub, self._force_pub, self._obst_pub], [self._cmd_sub],
                         {topics.relative(t): n for t, n in defaults.items()})

    def _wait_for_peers(self) -> None:
        """Until the start gate is open, saying what it waits for (at once, then every
        WAIT_REPORT s); an explicit one not met within ``startup_timeout`` (0: no limit) is an
        error, the default one a warning and a start without the peers."""
        explicit, gate = bool(self.config.gate), self._gate
        deadline = time.monotonic() + (self.config.startup_timeout or math.inf)
        report = time.monotonic()
        while not self._stop.is_set():
            missing = gate.missing()
            if not missing:
                return
            if time.monotonic() >= report:
                limit = self.config.startup_timeout
                self.get_logger().info(
                    f"waiting for {'; '.join(missing)} before step 0 "
                    f"({f'up to {limit:g} s' if limit else 'as long as it takes: startup_timeout 0'})")
                report = time.monotonic() + WAIT_REPORT
            if time.monotonic() > deadline:
                if explicit:
                    raise RuntimeError(f"start gate not met within startup_timeout = "
                                       f"{self.config.startup_timeout:g} s: waiting for "
                                       f"{'; '.join(missing)}")
                self.get_logger().warning(f"starting without {'; '.join(missing)}")
                return
            self._sleep_until(time.monotonic() + 0.01)

    def _summary(self) -> dict:
        w, wd = self.world, self.watchdog
        c = w.contact_wrench()
        return {"step": w.k, "sim_time": f"{w.t:.3f}", "mode": self.config.mode,
                "watchdog": "engaged" if wd.engaged else "ok",
                "watchdog_engagements": wd.engagements, "watchdog_releases": wd.releases,
                "rejected_commands": w.rejected, "hold_steps": w.hold_steps,
                **self.intake.counts(), "publisher_conflicts": "; ".join(self._conflicts),
                "overruns": self.overruns, "tool_contacts": c.contacts, "other_contacts": c.other_contacts}

    def _publish_diagnostics(self, message: str) -> None:
        c = self.intake
        level = ERROR if self._conflicts or self._over_speed else WARN if (
            self.watchdog.engaged or self.world.rejected or c.clamps or c.unlabelled
            or c.refused or c.guard_steps) else OK
        for problem in ([f"velocity guard: {self._over_speed}"] if self._over_speed else []) \
                + self._conflicts:
            message = f"{message}; {problem}"
        self._diag_pub.publish(diagnostics_msg(self.world.t, "sim_bridge", level, message,
                                               self._summary()))

    def _sync_view(self) -> None:
        if self._view is not None and not self._view.sync(self.world.data):
            self.get_logger().info("viewer closed: the sim goes on")
            self._view = None

    def stop_loop(self) -> None:
        """Stop the simulation loop (it ends at its next wait; nothing more is published)."""
        self._stop.set()
        t = self._thread
        if t is not None and t.is_alive() and threading.current_thread() is not t:
            t.join(timeout=5.0)

    def destroy_node(self):
        self.stop_loop()
        if self._view is not None:
            self._view.close()
        return super().destroy_node()


def _spin_until_finished(node: SimBridgeNode, stop: StopSignals) -> int:
    """Run the loop in this thread until the scenario's end or a stop signal, then deliver the
    last samples (after a stop too, for at most STOP_ACK_TIMEOUT: the state the loop published
    last has reached the controller, whose answer the recorder gets: the bag must hold the state
    too); the loop's exit code."""
    loop = ReceiveLoop([node])
    spin = CallerSpin(loop, stop, node.context, node.stop_loop)
    try:
        node.run_here(spin)
    finally:
        loop.close()
    spin.reraise()
    stopped = stop.requested.is_set()
    delivered = wait_for_acks(node, STOP_ACK_TIMEOUT) if stopped else wait_for_acks(node)
    if node.finished.is_set() and not stopped and not delivered:
        node.get_logger().warning("not every subscriber acknowledged the last samples within "
                                  "the ack timeout: a recorder may miss the run's end")
    return node.exit_code


def main(args=None) -> int:
    """Run until the scenario ends (exit 0), SIGINT (exit 0) or a failure (exit 1)."""
    return run_node(lambda: SimBridgeNode(own_thread=False), args, "sim_bridge",
                    _spin_until_finished)


if __name__ == "__main__":
    sys.exit(main())
