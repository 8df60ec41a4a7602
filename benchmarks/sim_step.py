"""Time one simulation step of sim_bridge: ``mj_step`` alone, and the node's whole per-step work.

"world step" = ``SimWorld.step`` alone (sim_bridge/world.py: command check, ``mj_step`` with the
contact sensors, the divergence check, applied torques, contact wrench, mocap obstacles); "node
step" = what the sim_bridge node does each step except ROS transport: its messages of the step
(``SimStateCodec.step``: /clock, /contact_wrench and /joint_states as serialized bytes, the two
previews on MPC steps as messages), the command checks of its ``_step`` (velocity guard, effort
clamp count: ``CommandIntake``), then ``SimWorld.step``; "+ serialization" also CDR-serializes
the messages that are not bytes yet (the previews: rclpy.serialization, what a publish does
before the middleware); "robot markers" = the /robot_markers of a publish (every 33rd step at
30 Hz: sim_bridge/link_shapes.py's poses by Pinocchio and their CDR bytes). The arm pushes on the E1 box (a constant τ = g(q0) + J^T F,
F = 20 N down) so the contact solver runs in every step. :func:`measure` returns the statistics
(bench.py).

    .venv/bin/python benchmarks/sim_step.py --repetitions 5000
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from sim_bridge.command_intake import CommandIntake
from sim_bridge.link_shapes import LinkShapes
from sim_bridge.state_codec import RobotMarkersCodec, SimStateCodec
from sim_bridge.world import SimWorld
from smooth_constraint_control.contract.scenario_file import load_scenario
from smooth_constraint_control.models.robot_model import load_robot_model

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import stats  # noqa: E402

LABELS = {"mj_step alone": "mj_step", "world step": "world_step", "node step": "node_step",
          "node step + serialization": "node_step_serialized", "robot markers": "robot_markers"}


def push_controller(w: SimWorld):
    """τ = g(q) + J^T [f; m] − 20 M(q) q̇: 20 N down on the box (PD on z without a box), PD on x, y
    and orientation
    (the controller of test/test_sim_world.py; computed outside the timed region)."""
    m, d = w.robot.model, w.robot.model.createData()
    fid = w.robot.frame_id(w.tool_frame)
    pin.framesForwardKinematics(m, d, w.scenario.q0)
    x0, R0 = d.oMf[fid].translation.copy(), d.oMf[fid].rotation.copy()

    def tau():
        q, qd = w.q, w.qd
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        v, e = J @ qd, x0 - d.oMf[fid].translation
        fz = -20.0 if w.scenario.box is not None else 400 * e[2] - 40 * v[2]  # no box: hold z
        f = np.array([400 * e[0] - 40 * v[0], 400 * e[1] - 40 * v[1], fz])
        rot = 2.0 * pin.log3(R0 @ d.oMf[fid].rotation.T) - 0.05 * v[3:]
        return w.gravity(q) + J.T @ np.r_[f, rot] - 20.0 * (M @ qd)

    return tau


def _stats(samples: list[float]) -> str:
    a = np.array(samples) * 1e6
    return f"median {np.median(a):8.1f} us   p99 {np.percentile(a, 99):8.1f} us   (n = {len(a)})"


def step_samples(n: int, scenario_file: str = "e1_force.yaml") -> tuple[dict[str, list[float]], float, object]:
    """({label: step times [s]}, % of timed steps with the tool in contact, scenario)."""
    scenario = load_scenario(scenario_file, load_robot_model())

    w = SimWorld(scenario)
    controller = push_controller(w)
    codec = SimStateCodec(w.robot.joint_names)
    intake = CommandIntake(w.robot.limits.tau_max, w.robot.limits.qd_max)

    def node_step(tau, serialize=None):
        msgs = codec.step(w, w.k)
        if serialize is not None:
            for _, m in msgs:
                if not isinstance(m, bytes):
                    serialize(m)
        if intake.over_speed(w.state_views()[1]):      # sim_bridge.node.SimBridgeNode._step
            tau = None
        intake.clamped(tau)
        w.step(tau)

    from rclpy.serialization import serialize_message

    results = {}
    contacts = []
    for label, ser in [("node step", None), ("node step + serialization", serialize_message)]:
        w.reset()
        for _ in range(200):  # warm-up, contact established
            node_step(controller(), ser)
        samples = []
        for _ in range(n):
            if w.done:
                w.reset()
            tau = controller()
            t0 = time.perf_counter()
            node_step(tau, ser)
            samples.append(time.perf_counter() - t0)
            contacts.append(w.contact_wrench().contacts)
        results[label] = samples

    w.reset()          # SimWorld.step alone (command check, mj_step, divergence check, wrench)
    samples = []
    for i in range(n + 200):
        if w.done:
            w.reset()
        tau = controller()
        t0 = time.perf_counter()
        w.step(tau)
        if i >= 200:
            samples.append(time.perf_counter() - t0)
    results["world step"] = samples

    w.reset()
    model, data = w.model, w.data
    samples = []
    for i in range(n + 200):
        if w.done:
            w.reset()
        data.ctrl[:] = controller()
        t0 = time.perf_counter()
        mujoco.mj_step(model, data)
        if i >= 200:
            samples.append(time.perf_counter() - t0)
    results["mj_step alone"] = samples

    links = LinkShapes(w.robot)          # the sim's /robot_markers (sim_bridge.node._publish_state)
    markers = RobotMarkersCodec(links.shapes)
    samples = []
    for i in range(n):
        t0 = time.perf_counter()
        markers.encode(i * 33_000_000, links.poses(w.state_views()[0]))
        samples.append(time.perf_counter() - t0)
    results["robot markers"] = samples
    return results, float(np.mean(np.array(contacts) > 0) * 100), scenario


def measure(repetitions: int = 3000, scenario_file: str = "e1_force.yaml") -> dict:
    """{mj_step, node_step, node_step_serialized: stats, contact_percent, scenario, dt}."""
    results, contacts, scenario = step_samples(repetitions, scenario_file)
    out = {LABELS[k]: stats(v) for k, v in results.items()}
    out.update(contact_percent=contacts, scenario=scenario.name, dt=scenario.dt)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repetitions", type=int, default=3000, help="timed steps per measurement")
    ap.add_argument("--scenario", default="e1_force.yaml")
    args = ap.parse_args(argv)
    results, contacts, scenario = step_samples(args.repetitions, args.scenario)
    print(f"sim_bridge step, scenario '{scenario.name}', dt = {scenario.dt} s, "
          f"tool in contact in {contacts:.0f} % of the timed steps, MuJoCo {mujoco.__version__}")
    for label in LABELS:
        print(f"  {label:27s} {_stats(results[label])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
