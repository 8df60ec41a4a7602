"""The floor of a two-process rclpy lockstep on this machine: a bare MuJoCo process and a lean
controller process, the system's round trip without anything of the system around it.

- "sim" (this process): the arm compiled from the URDF (``models.mujoco_model``), per step one
  ``Float64MultiArray`` state [t, q, q̇] out, then waits for the command, applies it, ``mj_step``;
- "controller" (a child process): on each state, Pinocchio's M(q) and h(q, q̇) and one DAQP solve
  of the joint-space QP min ‖M q̈ + h − τ‖² s.t. |τ| ≤ τ_max with q̈ from a PD law, then the
  command out. Both spin either rclpy's ``SingleThreadedExecutor`` or the package's receive loop
  (``node_support.receive_loop``), reliable, depth 10, the run's DDS profile (``system.dds``).

    .venv/bin/python benchmarks/floor_loop.py [--steps 3000] [--loop waitset|single]

Prints the real-time factor (steps × dt per wall second after the first reply).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import time

import numpy as np

from timing import stop_child

CONTROLLER = r"""
import sys
import daqp
import numpy as np
import pinocchio as pin
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
from smooth_constraint_control.models.robot_model import load_robot_model
from smooth_constraint_control.node_support.receive_loop import ReceiveLoop

robot = load_robot_model()
model, data = robot.model, robot.model.createData()
n = model.nv
tau_max = np.array(robot.limits.tau_max, float)  # writable: daqp takes memoryviews
q_ref = np.asarray([0.0, -0.6, 0.0, 1.5, 0.0, -1.0, 0.0])
rclpy.init()
node = rclpy.create_node("floor_controller")
qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
pub = node.create_publisher(Float64MultiArray, "/floor/command", qos)
H = np.eye(n)
sense = np.zeros(n, dtype=np.int32)

def on_state(msg):
    x = np.asarray(msg.data)
    q, v = x[1:1 + n], x[1 + n:1 + 2 * n]
    M = pin.crba(model, data, q)
    h = pin.nonLinearEffects(model, data, q, v)
    tau_des = M @ (100.0 * (q_ref - q) - 20.0 * v) + h
    tau, _f, _flag, _info = daqp.solve(H, -tau_des, np.zeros((0, n)), tau_max, -tau_max, sense)
    pub.publish(Float64MultiArray(data=[float(x[0]), *np.asarray(tau, float).tolist()]))

sub = node.create_subscription(Float64MultiArray, "/floor/state", on_state, qos)
if sys.argv[1] == "single":
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    spin = lambda: ex.spin_once(timeout_sec=0.1)
else:
    loop = ReceiveLoop([node])
    spin = lambda: loop.spin_once(0.1)
try:
    while rclpy.ok():
        spin()
except BaseException:
    if rclpy.ok():   # a failure while running (a shutdown by SIGTERM is the normal end)
        raise
"""


def measure(steps: int = 3000, loop: str = "waitset", timeout: float = 5.0) -> dict:
    import mujoco
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    from smooth_constraint_control.models.mujoco_model import compile_arm, qpos_indices
    from smooth_constraint_control.models.robot_model import load_robot_model
    from smooth_constraint_control.node_support.receive_loop import ReceiveLoop
    from smooth_constraint_control.system.dds import environment

    robot = load_robot_model()
    mj = compile_arm(robot)
    md = mujoco.MjData(mj)
    qi, vi = qpos_indices(mj, robot.joint_names)
    md.qpos[qi] = [0.0, -0.6, 0.0, 1.5, 0.0, -1.0416, 0.0]
    child = subprocess.Popen([sys.executable, "-c", CONTROLLER, loop], env=environment(),
                             stdout=subprocess.DEVNULL, stderr=sys.stderr)
    os.environ.update({k: v for k, v in environment().items() if k not in os.environ})
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("floor_sim", context=ctx)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        inbox = []
        node.create_subscription(Float64MultiArray, "/floor/command", lambda m: inbox.append(m), qos)
        pub = node.create_publisher(Float64MultiArray, "/floor/state", qos)
        if loop == "single":
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            spin = lambda t: ex.spin_once(timeout_sec=t)  # noqa: E731
        else:
            rl = ReceiveLoop([node])
            spin = rl.spin_once
        deadline = time.monotonic() + 60.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            spin(0.05)
        dt = mj.opt.timestep
        started = None
        for k in range(steps + 1):
            inbox.clear()
            state = Float64MultiArray(data=[k * dt, *md.qpos[qi].tolist(), *md.qvel[vi].tolist()])
            pub.publish(state)
            wait_until = time.monotonic() + (60.0 if k == 0 else timeout)
            resend = time.monotonic() + 0.5
            while not inbox and time.monotonic() < wait_until:
                spin(0.01)
                if k == 0 and time.monotonic() > resend:   # the reply path may match later
                    pub.publish(state)
                    resend = time.monotonic() + 0.5
            if not inbox:
                return {"loop": loop, "steps": k, "result": "no command within the timeout"}
            if k == 0:
                started = time.perf_counter()
                continue
            md.ctrl[:] = np.asarray(inbox[-1].data[1:])
            mujoco.mj_step(mj, md)
        wall = time.perf_counter() - started
        return {"loop": loop, "steps": steps, "wall_s": wall, "real_time_factor": steps * dt / wall,
                "step_us": 1e6 * wall / steps}
    finally:
        stop_child(child)
        rclpy.try_shutdown(context=ctx)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--loop", choices=("waitset", "single", "both"), default="both")
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(101, 200)))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    for loop in (("single", "waitset") if args.loop == "both" else (args.loop,)):
        print(json.dumps(measure(args.steps, loop)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
