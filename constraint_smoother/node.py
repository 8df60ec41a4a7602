"""The `constraint_smoother` node: previews in, smoothed bounds out (core: :mod:`.smoother`).

A thin ROS adapter: it declares the parameters of :class:`~.config.SmootherConfig`
(``node_support.ConfigParameters``), converts messages (``contract.bound_msgs``,
:mod:`.messages`), steps the core and publishes. Lockstep (docs/lockstep_protocol.md): for every
preview stamped t_k, one MPC step, the smoothed topics stamped t_k. ``free_running: true``: a
sim-time timer steps every T from the latest previews instead. Bad input is logged (throttled)
and the last good preview kept. A live parameter change rebuilds the core from the new config,
keeping the previews that still fit.
"""

from __future__ import annotations

import re
import sys
import time

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from smooth_constraint_control.contract import topics
from smooth_constraint_control.contract.bound_msgs import (MessageError, force_preview_from_msg,
                                                           obstacle_preview_from_msg,
                                                           smoothed_force_to_msg,
                                                           smoothed_obstacles_to_msg,
                                                           smoothed_radii_to_msg, time_from_msg)
from smooth_constraint_control.node_support.lifecycle import run_node
from smooth_constraint_control.node_support.parameters import ConfigParameters

from .config import SmootherConfig
from .messages import markers_msg
from .smoother import FUTURE_TOL, ConstraintSmoother

LOG_THROTTLE = 1.0   # [s] wall time between two logs of the same kind
_QOS = QoSProfile(depth=100, reliability=QoSReliabilityPolicy.RELIABLE,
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
        self.create_subscription(JointTrajectory, topics.relative(topics.FORCE_LIMIT_PREVIEW),
                                 self._on_force, _QOS)
        self.create_subscription(MultiDOFJointTrajectory, topics.relative(topics.OBSTACLE_PREVIEW),
                                 self._on_obst, _QOS)
        cfg = self.core.cfg
        if cfg.free_running:
            self.create_timer(cfg.mpc_step, self._on_timer)
        self.get_logger().info(f"constraint_smoother started: method {cfg.method}, N = {cfg.N}, "
                               f"{cfg.obstacle_formulation}, scenario {cfg.scenario_file}")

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

    def _warn(self, text: str) -> None:
        """Log, throttled per kind of message (its text without the numbers): 1 s wall time."""
        key = re.sub(r"[-+]?\d[\d.e+-]*", "#", text)
        now = time.monotonic()
        if now - self._logged.get(key, -np.inf) >= LOG_THROTTLE:
            self._logged[key] = now
            self.get_logger().warning(text)

    def _on_force(self, msg: JointTrajectory) -> None:
        self._on_preview(msg, force_preview_from_msg, self.core.set_force_preview, self._publish_force)

    def _on_obst(self, msg: MultiDOFJointTrajectory) -> None:
        self._on_preview(msg, obstacle_preview_from_msg, self.core.set_obstacle_preview,
                         self._publish_obstacles)

    def _on_preview(self, msg, from_msg, keep, publish) -> None:
        """Convert, validate (a bad preview is logged and the last good one kept) and, in
        lockstep, step at the message's stamp -- also after a refusal, from the last good
        preview, so the controller waiting for this MPC step is answered."""
        now = self._now()
        stamp = time_from_msg(msg.header.stamp)
        try:
            why = keep(from_msg(msg), now if now > 0 else None)
        except MessageError as e:
            why = f"{e}; last good preview kept"
        if why:
            self._warn(why)
        if not self.core.cfg.free_running:
            ok_stamp = now <= 0 or abs(stamp - now) <= FUTURE_TOL
            publish(stamp if ok_stamp else now)

    def _on_timer(self) -> None:
        t = self._now()
        self._publish_force(t)
        self._publish_obstacles(t)

    def _guarded(self, step, t: float, what: str):
        """``step(t)``, or None (logged, nothing published: the controller then holds the last
        bound and treats it as stale) if the core raises -- the node never stops on it."""
        try:
            return step(t)
        except Exception as exc:  # noqa: BLE001 - reported; a smoother bug must not stop the node
            self._warn(f"smoothing the {what} at t={t:.3f} failed ({exc!r}): nothing published")
            return None

    def _publish_force(self, t: float) -> None:
        if not self.core.cfg.force_bound_ids:
            return                                     # no force bound: nothing to smooth
        s = self._guarded(self.core.step_force, t, "force limits")
        self._log_events()
        if s is not None and np.all(np.isfinite(s.values)) and np.all(np.isfinite(s.rates)):
            self.pub_force.publish(smoothed_force_to_msg(s))

    def _publish_obstacles(self, t: float) -> None:
        if not self.core.cfg.obstacle_ids:
            return                                     # no obstacle: nothing to smooth
        s = self._guarded(self.core.step_obstacles, t, "obstacles")
        self._log_events()
        if s is None or not all(np.all(np.isfinite(a)) for a in (s.positions, s.velocities, s.accelerations)):
            return
        self.pub_obst.publish(smoothed_obstacles_to_msg(s))
        radii = smoothed_radii_to_msg(s)
        if radii is not None:
            self.pub_radii.publish(radii)
        self.pub_markers.publish(markers_msg(s, self.core.obstacle_preview, self.core.cfg.obstacle_radii))

    def _log_events(self) -> None:
        ev = self.core.pop_events()
        for e in ev[-3:]:
            self._warn(e)


def main(args=None) -> int:
    return run_node(ConstraintSmootherNode, args, "constraint_smoother")


if __name__ == "__main__":
    sys.exit(main())
