#!/usr/bin/env python3
"""Feed the constraint_smoother as any planner would, and print the smoothed bounds it sends back.

Start the smoother on its own parameters (no scenario), running on its own timer:

    ros2 run smooth_constraint_control constraint_smoother --ros-args -p free_running:=true \
        -p obstacle_ids:="[box]" -p obstacle_radii:="[0.1]" -p obstacle_sides:="[1, 1, 1]" \
        -p force_bound_ids:="[grip]"

then, in a second terminal:

    python3 examples/smoother_client.py          # or: --duration 3.0

Every 10 ms for ``--duration`` seconds it publishes, stamped with its clock, what a planner knows
of the next 1.5 s: the sphere ``box`` (radius 0.1 m) at x = 0.4 m that will jump to x = 0.6 m,
towards the robot (on its +x side: obstacle_sides [1, 1, 1]), 1 s after the start, and the force
limit ``grip``, 50 N dropping to 10 N at the same instant (a discontinuous constraint each,
``/constraints/obstacle_preview``, ``/constraints/force_limit_preview``). It prints what comes
back on ``/constraints/smoothed_obstacles`` and ``/constraints/smoothed_force_limits``, evaluated
at its stamp: the smoothed sphere moves towards the robot and the smoothed limit comes down
before the jump, never less conservative than the raw bound. Only rclpy and the standard message
packages: nothing of this package is imported.
"""

from __future__ import annotations

import argparse
import sys

import rclpy
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Transform, Vector3
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import (JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory,
                                 MultiDOFJointTrajectoryPoint)

HORIZON, JUMP_AFTER = 1.5, 1.0         # [s] the preview's length, the jump's time after the start
BEFORE, AFTER = 0.4, 0.6               # [m] the sphere's x before and after the jump
LIMIT_BEFORE, LIMIT_AFTER = 50.0, 10.0  # [N] the force limit before and after


def _duration(t: float) -> Duration:
    ns = round(t * 1e9)
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class Planner(Node):
    def __init__(self, duration: float):
        super().__init__("smoother_client")
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.obstacles = self.create_publisher(MultiDOFJointTrajectory,
                                               "/constraints/obstacle_preview", qos)
        self.limits = self.create_publisher(JointTrajectory, "/constraints/force_limit_preview", qos)
        self.create_subscription(MultiDOFJointTrajectory, "/constraints/smoothed_obstacles",
                                 self.on_obstacles, qos)
        self.create_subscription(JointTrajectory, "/constraints/smoothed_force_limits",
                                 self.on_limits, qos)
        self.start = None
        self.duration = duration
        self.heard = {"obstacles": 0, "limits": 0}
        self.timer = self.create_timer(0.01, self.publish)

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def publish(self) -> None:
        """The previews of [now, now + HORIZON]: zero-order-hold breakpoints, a point at the jump."""
        now = self.now()
        if self.start is None:
            if self.obstacles.get_subscription_count() == 0:
                return                                   # the smoother is not there yet
            self.start = now
        elapsed = now - self.start
        if elapsed > self.duration:
            self.timer.cancel()
            return
        stamp = self.get_clock().now().to_msg()
        jump = JUMP_AFTER - elapsed                      # the jump's offset in this preview
        points = [(0.0, jump <= 0.0)] + ([(jump, True)] if 0.0 < jump <= HORIZON else [])
        obstacles = MultiDOFJointTrajectory(joint_names=["box"])
        obstacles.header.stamp, obstacles.header.frame_id = stamp, "world"
        limits = JointTrajectory(joint_names=["grip"])
        limits.header.stamp = stamp
        for offset, jumped in points:
            x = AFTER if jumped else BEFORE
            obstacles.points.append(MultiDOFJointTrajectoryPoint(
                transforms=[Transform(translation=Vector3(x=x, y=0.0, z=0.3))],
                time_from_start=_duration(offset)))
            limits.points.append(JointTrajectoryPoint(
                positions=[LIMIT_AFTER if jumped else LIMIT_BEFORE], time_from_start=_duration(offset)))
        self.obstacles.publish(obstacles)
        self.limits.publish(limits)

    def on_obstacles(self, msg: MultiDOFJointTrajectory) -> None:
        self.heard["obstacles"] += 1
        if self.heard["obstacles"] % 20 == 1 and self.start is not None:
            t = _seconds(msg.header.stamp) - self.start
            x = msg.points[0].transforms[0].translation.x
            print(f"t = {t:6.3f} s  smoothed box: x = {x:.4f} m (raw "
                  f"{AFTER if t >= JUMP_AFTER else BEFORE} m)", flush=True)

    def on_limits(self, msg: JointTrajectory) -> None:
        self.heard["limits"] += 1
        if self.heard["limits"] % 20 == 1 and self.start is not None:
            t = _seconds(msg.header.stamp) - self.start
            print(f"t = {t:6.3f} s  smoothed grip: {msg.points[0].positions[0]:7.3f} N "
                  f"(raw {LIMIT_AFTER if t >= JUMP_AFTER else LIMIT_BEFORE} N)", flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="previews in, smoothed bounds out")
    parser.add_argument("--duration", type=float, default=2.0, help="seconds of previews")
    parser.add_argument("--wait", type=float, default=30.0,
                        help="seconds to wait for the smoother before giving up")
    args, ros_args = parser.parse_known_args(argv)
    rclpy.init(args=ros_args)
    node = Planner(args.duration)
    t0 = node.now()
    try:
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.05)
            if node.start is None and node.now() - t0 > args.wait:
                print("no constraint_smoother on /constraints/obstacle_preview", file=sys.stderr)
                return 1
            if node.start is not None and node.now() - node.start > args.duration + 0.5:
                break
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(f"heard {node.heard['obstacles']} smoothed obstacle and {node.heard['limits']} "
          "smoothed force-limit messages")
    return 0 if all(node.heard.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
