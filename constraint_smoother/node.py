"""The `constraint_smoother` node: previews in, smoothed bounds out (core: :mod:`.smoother`).

Lockstep (docs/lockstep_protocol.md): for every preview stamped t_k, one MPC step, the smoothed
topics stamped t_k. ``free_running: true``: a sim-time timer steps every T from the latest
previews instead. Bad input is logged (throttled) and the last good preview kept.
"""

from __future__ import annotations

import re
import sys
import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

from smooth_constraint_control.contract.bound_msgs import (WORLD_FRAME, MessageError, force_preview_from_msg,
                                                  obstacle_preview_from_msg, smoothed_force_to_msg,
                                                  smoothed_obstacles_to_msg, smoothed_radii_to_msg,
                                                  time_from_msg, time_to_msg)
from smooth_constraint_control.node_support.lifecycle import Param, declare_parameters, run_node

from .smoother import FUTURE_TOL, METHODS, ConstraintSmoother, config_from_parameters

PARAMS = [
    Param("robot_description_file", "", "URDF path; empty = the package's KUKA LWR 4+"),
    Param("method", "mpc", f"smoothing method: one of {', '.join(METHODS)}"),
    Param("mpc_step", 0.01, "MPC step T [s]", min=1e-4, max=1.0),
    Param("horizon", 1.5, "preview horizon N_T [s] (a multiple of T)", min=0.04, max=10.0),
    Param("alpha", 1e5, "obstacle tracking weight alpha (eq. 19)", min=1e-12),
    Param("beta", 1.0, "obstacle jerk weight beta (eq. 19)", min=1e-12),
    Param("gamma", 0.1, "force-limit rate weight gamma [s^2] (eq. 14)", min=1e-12),
    Param("lambda_", 0.01, "regulation term lambda of the dynamic weights (eq. 21) [m]", min=1e-12),
    Param("force_bound_ids", ["contact_normal"], "ids of the force bounds to smooth"),
    Param("coupling_matrix", [0.0], "coupling rows C (flattened, row-major): C f_bar <= 0; "
          "all-zero rows are ignored"),
    Param("coupling_shape", [1, 1], "shape [rows, cols] of coupling_matrix; cols = number of force ids"),
    Param("obstacle_ids", ["obstacle_1"], "ids of the obstacles to smooth"),
    Param("obstacle_radii", [0.05], "sphere radius per obstacle id [m]"),
    Param("obstacle_sides", [-1, -1, 1], "per obstacle id, the robot's side (-1/+1) along x, y, z "
          "(per_axis formulation, eq. 19)"),
    Param("obstacle_formulation", "per_axis", "per_axis (paper eq. 19) or sphere (3-D, publishes radii)"),
    Param("overshoot_cap", True, "per_axis formulation: cap the smoothed centre at the most "
          "robot-side raw centre of the preview (no overshoot toward the robot; false = the paper's "
          "eq. 19 alone)"),
    Param("radius_rate_weight", 0.1, "sphere formulation: weight of the radius rate [s^2]", min=1e-12),
    Param("margin", 0.0, "extra tightening of the force bounds in the QP [N] (the committed step is "
          "made exact anyway)", min=0.0, max=1e-2),
    Param("free_running", False, "step on a sim-time timer every T instead of once per preview"),
]

LOG_THROTTLE = 1.0   # [s] wall time between two logs of the same kind
_QOS = QoSProfile(depth=100, reliability=QoSReliabilityPolicy.RELIABLE,
                  history=QoSHistoryPolicy.KEEP_LAST)


class ConstraintSmootherNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("constraint_smoother", **kwargs)
        self.params = declare_parameters(self, PARAMS)
        self._logged: dict[str, float] = {}
        self.core = ConstraintSmoother(config_from_parameters(self.params))
        self.add_on_set_parameters_callback(self._on_params)
        self.pub_force = self.create_publisher(JointTrajectory, "/constraints/smoothed_force_limits", _QOS)
        self.pub_obst = self.create_publisher(MultiDOFJointTrajectory, "/constraints/smoothed_obstacles", _QOS)
        self.pub_radii = self.create_publisher(JointTrajectory, "/constraints/smoothed_obstacle_radii", _QOS)
        self.pub_markers = self.create_publisher(MarkerArray, "/constraints/markers", 10)
        self.create_subscription(JointTrajectory, "/constraints/force_limit_preview", self._on_force, _QOS)
        self.create_subscription(MultiDOFJointTrajectory, "/constraints/obstacle_preview", self._on_obst, _QOS)
        self._timer = None
        if self.params["free_running"]:
            self._timer = self.create_timer(self.core.cfg.T, self._on_timer)
        self.get_logger().info(f"constraint_smoother started: method {self.core.cfg.method}, "
                               f"N = {self.core.cfg.N}, {self.core.cfg.obstacle_formulation}")

    # -- parameters --------------------------------------------------------------------------
    def _on_params(self, params) -> SetParametersResult:
        new = dict(self.params)
        for prm in params:
            if prm.name not in new:
                continue
            if prm.name in ("free_running", "robot_description_file"):
                return SetParametersResult(successful=False, reason=f"{prm.name} is fixed at start-up")
            new[prm.name] = prm.value
        try:
            cfg = config_from_parameters(new)
        except (ValueError, TypeError) as e:
            return SetParametersResult(successful=False, reason=str(e))
        self.params = new
        core = ConstraintSmoother(cfg)
        # the previews carry over where they still fit the new ids (validated again)
        if self.core.force_preview is not None:
            core.set_force_preview(self.core.force_preview)
        if self.core.obstacle_preview is not None:
            core.set_obstacle_preview(self.core.obstacle_preview)
        self.core = core
        return SetParametersResult(successful=True)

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
        if not self.params["free_running"]:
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
            return                                     # force_bound_ids [""]: nothing to smooth
        s = self._guarded(self.core.step_force, t, "force limits")
        self._log_events()
        if s is not None and np.all(np.isfinite(s.values)) and np.all(np.isfinite(s.rates)):
            self.pub_force.publish(smoothed_force_to_msg(s))

    def _publish_obstacles(self, t: float) -> None:
        if not self.core.cfg.obstacle_ids:
            return                                     # obstacle_ids [""]: nothing to smooth
        s = self._guarded(self.core.step_obstacles, t, "obstacles")
        self._log_events()
        if s is None or not all(np.all(np.isfinite(a)) for a in (s.positions, s.velocities, s.accelerations)):
            return
        self.pub_obst.publish(smoothed_obstacles_to_msg(s))
        radii = smoothed_radii_to_msg(s)
        if radii is not None:
            self.pub_radii.publish(radii)
        self.pub_markers.publish(self._markers(s))

    def _log_events(self) -> None:
        ev = self.core.pop_events()
        for e in ev[-3:]:
            self._warn(e)

    def _markers(self, s) -> MarkerArray:
        arr = MarkerArray()
        raw = self.core.obstacle_preview.at(s.stamp)
        pidx = [self.core.obstacle_preview.ids.index(i) for i in s.ids]
        for k, oid in enumerate(s.ids):
            r = self.core.cfg.obstacle_radii[k]
            rs = s.radii[0, k] if s.radii is not None else r
            for j, (ns, c, rad, rgba) in enumerate((("real", raw[pidx[k]], r, (1.0, 0.2, 0.2, 0.6)),
                                                    ("smoothed", s.positions[0, k], rs, (0.2, 0.4, 1.0, 0.3)))):
                m = Marker()
                m.header.frame_id = WORLD_FRAME
                m.header.stamp = time_to_msg(s.stamp)
                m.ns, m.id, m.type, m.action = f"{ns}/{oid}", k, Marker.SPHERE, Marker.ADD
                m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in c)
                m.pose.orientation.w = 1.0
                m.scale.x = m.scale.y = m.scale.z = float(2 * rad)
                m.color.r, m.color.g, m.color.b, m.color.a = rgba
                arr.markers.append(m)
        return arr


def main(args=None) -> int:
    return run_node(ConstraintSmootherNode, args)


if __name__ == "__main__":
    sys.exit(main())
