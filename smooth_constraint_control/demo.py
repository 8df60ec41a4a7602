"""``make demo``: the main job's entry point.

Until the [main job] issue lands this runs a short closed-loop smoke run: the LWR 4+ in MuJoCo,
commanded by Pinocchio's gravity torque g(q) every 1 ms step for 2 s, and prints how far it drifts
and what the package holds.
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np
import pinocchio as pin

from .mujoco_model import compile_arm, qpos_indices
from .robot_model import load_robot_model


def smoke_run(seconds: float = 2.0) -> float:
    """Gravity compensation closed loop; returns max |q - q0| [rad]."""
    robot = load_robot_model(required_frames=["tool_tip"])
    mj = compile_arm(robot, frames=["tool_tip"])
    data = mujoco.MjData(mj)
    qa, va = qpos_indices(mj, robot.joint_names)
    q0 = np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0])
    data.qpos[qa] = q0
    pdata = robot.model.createData()
    drift = 0.0
    for _ in range(int(round(seconds / mj.opt.timestep))):
        q = data.qpos[qa].copy()
        data.ctrl[:] = pin.computeGeneralizedGravity(robot.model, pdata, q)
        mujoco.mj_step(mj, data)
        drift = max(drift, float(np.abs(data.qpos[qa] - q0).max()))
    return drift


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    args = parser.parse_args(argv)
    drift = smoke_run(args.seconds)
    print(f"smoke run: LWR 4+ in MuJoCo under Pinocchio gravity compensation for {args.seconds} s,"
          f" max joint drift {drift:.2e} rad")
    print("executables: constraint_smoother, whole_body_controller, sim_bridge "
          "(the experiments of the paper arrive with the [main job] issue)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
