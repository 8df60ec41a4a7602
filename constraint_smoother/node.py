"""The `constraint_smoother` node: previews in, smoothed bounds out (core: :mod:`.smoother`).

A thin ROS adapter: it declares the parameters of :class:`~.config.SmootherConfig`
(``node_support.ConfigParameters``), converts messages (``contract.bound_msgs``,
:mod:`.messages`), steps the core and publishes. Lockstep (docs/lockstep_protocol.md): for every
preview stamped t_k, one MPC step, the smoothed topics stamped t_k. ``free_running: true``: a
sim-time timer steps every T from the latest previews instead (the first preview of each kind is
answered at once, as in lockstep: the controller's first command waits for it). A live parameter change rebuilds
the core from the new config, keeping the previews that still fit.

Bad input is refused with one (throttled) log line naming the field and the value, counted in
``/constraint_smoother/diagnostics``, and the last good preview kept (:mod:`.preview_check`); a
preview larger than ``max_preview_bytes`` is refused before it is decoded (the subscriptions take
the serialized message). A second publisher on a preview topic is reported as an ERROR.
"""

from __future__ import annotations

import re
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.serialization import deserialize_message
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from smooth_constraint_control.contract import topics
from smooth_constraint_control.contract.bound_msgs import (MessageError, force_preview_from_msg,
                                                           obstacle_preview_from_msg, time_from_msg)
from smooth_constraint_control.contract.bounds import SmoothedForceLimits
from smooth_constraint_control.node_support.bound_codecs import force_codec, obstacles_codec
from smooth_constraint_control.node_support.graph import PublisherWatch
from smooth_constraint_control.node_support.lifecycle import prioritised_spin, run_node
from smooth_constraint_control.node_support.parameters import ConfigParameters
from smooth_constraint_control.node_support.start_gate import ReadersGate

from .config import SmootherConfig
from .messages import diagnostics_msg, markers_msg
from .preview_hold import HELD, PreviewHold
from .smoother import ConstraintSmoother

LOG_THROTTLE = 1.0   # [s] wall time between two logs of the same kind
GRAPH_PERIOD = 1.0   # [s] wall time between two looks at who publishes the previews
_QOS = QoSProfile(depth=100, reliability=QoSReliabilityPolicy.RELIABLE,
                  history=QoSHistoryPolicy.KEEP_LAST)
#: previews: one per MPC step, answered at once; a short queue bounds what a burst can hold
_PREVIEW_QOS = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE,
                          history=QoSHistoryPolicy.KEEP_LAST)


class ConstraintSmootherNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("constraint_smoother", **kwargs)
        self._logged: dict[str, float] = {}
        self.parameters = ConfigParameters(self, SmootherConfig, self._apply)
        self.core = ConstraintSmoother(self.parameters.config)
        pub = lambda kind, topic, depth=_QOS: self.create_publisher(kind, topics.relative(topic), depth)  # noqa: E731
        self.pub_force = pub(JointTrajectory, topics.SMOOTHED_FORCE_LIMITS)
        self.pub_obst = pub(MultiDOFJointTrajectory, topics.SMOOTHED_OBSTACLES)
        self.pub_radii = pub(JointTrajectory, topics.SMOOTHED_OBSTACLE_RADII)
        self.pub_markers = pub(MarkerArray, topics.MARKERS, 10)
        self.pub_diag = pub(DiagnosticArray, topics.SMOOTHER_DIAGNOSTICS)
        self._readers = ReadersGate(self, [self.pub_force, self.pub_obst, self.pub_radii])
        # the smoothed bounds go out serialized (the bytes rclpy's serializer makes of the
        # contract's *_to_msg, without building the 151-point messages: bound_codecs)
        self._codecs = {"force": force_codec(), "obstacles": obstacles_codec(), "radii": force_codec()}
        subs = [self.create_subscription(kind, topics.relative(topic), callback, _PREVIEW_QOS,
                                         raw=True)
                for kind, topic, callback in (
                    (JointTrajectory, topics.FORCE_LIMIT_PREVIEW, self._on_force),
                    (MultiDOFJointTrajectory, topics.OBSTACLE_PREVIEW, self._on_obst))]
        self._watch = PublisherWatch(self, subs)
        self._conflicts: list[str] = []
        self._counts = {"steps": 0, "refused": 0, "held": 0, "events": 0}
        self._hold = PreviewHold()           # free running: previews ahead of a lagging clock
        self._issues: list[tuple[int, str]] = []
        self._step_times: list[float] = []
        self._answered: set[str] = set()     # the preview kinds answered once
        cfg = self.core.cfg
        self.create_timer(GRAPH_PERIOD, self._on_graph, clock=Clock(clock_type=ClockType.STEADY_TIME))
        if cfg.free_running:
            self.create_timer(cfg.mpc_step, self._on_timer)
        self.get_logger().info(f"constraint_smoother started: method {cfg.method}, N = {cfg.horizon_steps}, "
                               f"{cfg.obstacle_formulation}, scenario {cfg.scenario_file or '(none)'}")

    def _apply(self, config: SmootherConfig) -> None:
        """A live parameter change (checked like at start-up by ConfigParameters): a new core,
        with the previews carried over where they still fit the new ids (validated again)."""
        core = ConstraintSmoother(config)
        if self.core.force_preview is not None:
            core.set_force_preview(self.core.force_preview)
        if self.core.obstacle_preview is not None:
            core.set_obstacle_preview(self.core.obstacle_preview)
        self.core = core

    # -- callbacks ---------------------------------------------------------------------------
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _warn(self, text: str, error: bool = False) -> None:
        """Log, throttled per kind of message (its text without the numbers): 1 s wall time."""
        key = re.sub(r"[-+]?\d[\d.e+-]*", "#", text)
        now = time.monotonic()
        if now - self._logged.get(key, -np.inf) >= LOG_THROTTLE:
            self._logged[key] = now
            if error:     # two call sites: rclpy refuses two severities from one
                self.get_logger().error(text)
            else:
                self.get_logger().warning(text)

    def _refused(self, why: str) -> None:
        self._counts["refused"] += 1
        self._issues.append((1, why))
        self._warn(why)

    def _on_graph(self) -> None:
        self._conflicts = self._watch.conflicts()
        for text in self._conflicts:
            self._warn(text, error=True)

    def _diagnostics(self, t: float) -> None:
        """Every ``diagnostics_every`` steps, and at once after a refusal or an event."""
        if self._counts["steps"] % self.core.cfg.diagnostics_every and not self._issues:
            return
        issues = self._issues + [(2, c) for c in self._conflicts]
        level = max((lvl for lvl, _ in issues), default=0)
        w = self._step_times
        values = {"stamp": f"{t:.6f}", "method": self.core.cfg.method,
                  "step_time_us": f"{w[-1] * 1e6:.1f}" if w else "",
                  "step_time_max_us": f"{max(w) * 1e6:.1f}" if w else "",
                  **{k: str(v) for k, v in self._counts.items()}}
        message = "; ".join(dict.fromkeys(text for _, text in issues)) or "ok"
        self.pub_diag.publish(diagnostics_msg(t, level, message, values))
        self._issues, self._step_times = [], []

    def _on_force(self, data: bytes) -> None:
        self._on_preview(data, JointTrajectory, force_preview_from_msg, self.core.set_force_preview,
                         self._publish_force, "force_limit_preview")

    def _on_obst(self, data: bytes) -> None:
        self._on_preview(data, MultiDOFJointTrajectory, obstacle_preview_from_msg,
                         self.core.set_obstacle_preview, self._publish_obstacles, "obstacle_preview")

    def _on_preview(self, data: bytes, kind, from_msg, keep, publish, what: str) -> None:
        """Size-check, decode, validate (a bad preview is logged and the last good one kept)
        and, in lockstep, step at the message's stamp -- also after a refusal, from the last
        good preview, so the controller waiting for this MPC step is answered -- unless the
        stamp is ahead of sim time by more than future_tolerance (not a step of this run).
        Free running, a preview ahead of the node's lagging clock by at most future_hold is held
        for the timer instead (:mod:`.preview_hold`)."""
        cfg = self.core.cfg
        if len(data) > cfg.max_preview_bytes:
            self._refused(f"{what} refused: {len(data)} bytes, more than max_preview_bytes = "
                          f"{cfg.max_preview_bytes}; not decoded, last good preview kept")
            return
        msg = deserialize_message(data, kind)
        now = self._now()
        stamp = time_from_msg(msg.header.stamp)
        try:
            preview = from_msg(msg)
        except MessageError as e:
            preview, why = None, f"{what} refused: {e}; last good preview kept"
        else:
            held = self._hold.offer(cfg, what, preview, now) if cfg.free_running else None
            if held is not None:                   # taken by the timer when sim time reaches it
                self._counts["held"] += held == HELD
                return
            why = keep(preview, now)
        if why:
            self._refused(why)
        else:
            self._hold.taken(what, preview.stamp)
        # lockstep: every preview answered at once; free running: the first of each kind too
        # (the controller's first command waits for it; the timer only steps after one T)
        first = what not in self._answered
        if (not cfg.free_running or first) and stamp <= now + cfg.future_tolerance + 1e-9:
            self._answered.add(what)
            # the first answer waits until the smoothed topics reach the controller and the
            # recorder (start_gate); without it, under the real `ros2 launch` 4 of 20 bags lacked
            # the first smoothed message and one run stalled 50 s
            missing = self._readers.wait(cfg.gate)
            if missing:
                self._warn(f"first answer without all of its readers: {'; '.join(missing)}")
            publish(stamp)

    def _on_timer(self) -> None:
        """Free running: the held previews now due (:mod:`.preview_hold`) kept, checked as any
        other, then one MPC step of each bound at sim time."""
        t = self._now()
        for what, keep in (("force_limit_preview", self.core.set_force_preview),
                           ("obstacle_preview", self.core.set_obstacle_preview)):
            held = self._hold.due(self.core.cfg, what, t)
            why = None if held is None else keep(held, t)
            if why:
                self._refused(why)
        self._publish_force(t)
        self._publish_obstacles(t)

    def _guarded(self, step, t: float, what: str):
        """``step(t)``, or None (logged, nothing published: the controller then holds the last
        bound and treats it as stale) if the core raises -- the node never stops on it."""
        t0 = time.perf_counter()
        try:
            return step(t)
        except Exception as exc:  # noqa: BLE001 - reported; a smoother bug must not stop the node
            self._issues.append((2, f"smoothing the {what} at t={t:.3f} failed ({exc!r})"))
            self._warn(f"smoothing the {what} at t={t:.3f} failed ({exc!r}): nothing published",
                       error=True)
            return None
        finally:
            self._step_times.append(time.perf_counter() - t0)

    def _publish_force(self, t: float) -> None:
        if not self.core.cfg.force_bound_ids:
            return                                     # no force bound: nothing to smooth
        s = self._guarded(self.core.step_force, t, "force limits")
        self._log_events(t)
        if s is not None and np.all(np.isfinite(s.values)) and np.all(np.isfinite(s.rates)):
            self.pub_force.publish(self._codecs["force"].encode(s))

    def _publish_obstacles(self, t: float) -> None:
        if not self.core.cfg.obstacle_ids:
            return                                     # no obstacle: nothing to smooth
        s = self._guarded(self.core.step_obstacles, t, "obstacles")
        self._log_events(t)
        if s is None or not all(np.all(np.isfinite(a)) for a in (s.positions, s.velocities, s.accelerations)):
            return
        self.pub_obst.publish(self._codecs["obstacles"].encode(s))
        if s.radii is not None:   # smoothed_radii_to_msg: the radii as a force-limit trajectory
            radii = SmoothedForceLimits(s.stamp, s.ids, s.times, s.radii, s.radius_rates)
            self.pub_radii.publish(self._codecs["radii"].encode(radii))
        self.pub_markers.publish(markers_msg(s, self.core.obstacle_preview, self.core.cfg.obstacle_radii))

    def _log_events(self, t: float) -> None:
        ev = self.core.pop_events()
        self._counts["steps"] += 1
        self._counts["events"] += len(ev)
        self._issues.extend((1, e) for e in ev[-3:])
        for e in ev[-3:]:
            self._warn(e)
        self._diagnostics(t)


def _priority(node: ConstraintSmootherNode) -> int:
    """Free running: SCHED_FIFO ``thread_priority`` for the spin and the process's middleware
    threads (node_support.realtime; the sim's loop and the controller stay above it). In 3
    interleaved pairs of 20 s real-time E2 runs: 0, 0, 0 stale-bounds errors at the controller
    against 0, 3, 3 at normal priority, the same overruns."""
    cfg = node.core.cfg
    return cfg.thread_priority if cfg.free_running else 0


def main(args=None) -> int:
    return run_node(ConstraintSmootherNode, args, "constraint_smoother", prioritised_spin(_priority))


if __name__ == "__main__":
    sys.exit(main())
