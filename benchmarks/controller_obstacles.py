"""The controller tick against the number of obstacles (``make bench`` section ``obstacles``):
1, 4, 16 and 64 spheres, in three placements, each next to the floor of its library calls.

- ``feasible``: spheres of 3 cm on a ring 0.25 m around the tool, 0.10 m above it (every one
  within the activation distance of some link, the QP feasible);
- ``on_the_arm``: spheres of 5 cm 0.15 m from the tool in seeded random directions, some inside
  the arm from the first tick: the hard QP is infeasible every tick and the relaxed QP
  (fallback 1, soft rows) answers;
- ``far``: spheres of 3 cm 5 m away (the broad phase's case: beyond every link's reach).

Each configuration is a WholeBodyController on the KUKA LWR 4+ (the default path: compiled, the
native update, DAQP; ``report_active`` off, the obstacles as one ObstacleTable, as the node runs
it) on its own Pinocchio forward-dynamics closed loop from the E2 start; the configurations take
turns in blocks of ``--block`` ticks so that a drifting load hits each alike. The floor, on the same states right
after the tick: Pinocchio's and coal's binding calls of the model update for every pair
(floors.PinocchioFloor: computeAllTerms, the frames, computeDistances, the reads of coal's
results) plus ``daqp.solve`` on the tick's own hard call (floors.DaqpFloor) and, where the tick
fell back, on its own relaxed call. Medians and p99 [µs].

    .venv/bin/python benchmarks/controller_obstacles.py [--repetitions 1500] [--block 50]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import daqp
import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
from floors import DaqpFloor, PinocchioFloor  # noqa: E402
from timing import fmt, stats  # noqa: E402

from smooth_constraint_control.models.robot_model import load_robot_model  # noqa: E402
from whole_body_controller.bound_inputs import ObstacleState  # noqa: E402
from whole_body_controller.config import ControllerConfig  # noqa: E402
from whole_body_controller.controller import WholeBodyController  # noqa: E402
from whole_body_controller.obstacle_table import ObstacleTable  # noqa: E402

Q0 = np.array([0.0, -0.6, 0.0, 1.5, 0.0, -1.0416, 0.0])
COUNTS = (1, 4, 16, 64)
PLACEMENTS = ("feasible", "on_the_arm", "far")
WARM = 100      # ticks of each loop before the timings (the fallback's warm start, numba, caches)


def obstacles(placement: str, n: int, tip: np.ndarray) -> ObstacleTable:
    """The n spheres of a placement around the tool position ``tip`` (see the module docstring),
    as a table: what the node's bound evaluation gives the tick."""
    if placement == "feasible":
        ang = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False) + 0.3
        centres = [tip + [0.25 * np.cos(a), 0.25 * np.sin(a), 0.10] for a in ang]
        radius = 0.03
    else:
        dv = np.random.default_rng(0 if placement == "on_the_arm" else 1).normal(size=(n, 3))
        dv /= np.linalg.norm(dv, axis=1)[:, None]
        if placement == "on_the_arm":
            centres, radius = [tip + 0.15 * v + [0.0, 0.0, 0.05] for v in dv], 0.05
        else:
            centres, radius = [tip + 5.0 * v for v in dv], 0.03
    return ObstacleTable.of({f"o{i}": ObstacleState(np.asarray(c, float), np.zeros(3),
                                                    np.zeros(3), radius, 0.0)
                             for i, c in enumerate(centres)})


class Loop:
    """One configuration: its controller, its closed loop, its samples."""

    def __init__(self, robot, placement: str, n: int, tip: np.ndarray):
        self.obstacles = obstacles(placement, n, tip)
        radius = next(iter(self.obstacles.values())).radius
        self.ctrl = WholeBodyController(robot, ControllerConfig(
            task_mode="motion", obstacle_ids=list(self.obstacles), obstacle_radii=[radius] * n))
        self.ctrl.report_active = False
        self.m, self.d = robot.model, robot.model.createData()
        self.pin_floor, self.daqp_floor = PinocchioFloor(self.ctrl.state), DaqpFloor(self.ctrl)
        self.centres = {oid: o.centre for oid, o in self.obstacles.items()}
        self.q, self.qd, self.k = Q0.copy(), np.zeros(7), 0
        self.tick, self.floor, self.fallbacks = [], [], {}
        for _ in range(WARM):
            self.step(record=False)

    def step(self, record: bool = True) -> None:
        res = self.ctrl.tick(self.k * 1e-3, self.q, self.qd, self.obstacles, {})
        if record:
            self.tick.append(res.tick_time)
            self.fallbacks[res.fallback] = self.fallbacks.get(res.fallback, 0) + 1
            floor = self.pin_floor.time(self.q, self.qd, self.centres)[0]
            floor += self.daqp_floor.time(self.ctrl.problem)[0]
            if res.fallback == "slack":
                H, f, A, hi, lo, sense, settings = self.ctrl.solver.last_relaxed_call
                t0 = time.perf_counter()
                daqp.solve(H, f, A, hi, lo, sense, **settings)
                floor += time.perf_counter() - t0
            self.floor.append(floor)
        qdd = pin.aba(self.m, self.d, self.q, self.qd, res.tau)
        self.qd = self.qd + 1e-3 * qdd
        self.q = self.q + 1e-3 * self.qd
        self.k += 1


def measure(repetitions: int = 1500, block: int = 50) -> dict:
    """{placement: {n: {tick, floor (stats), ratio (medians), fallbacks}}}, plus the per-obstacle
    cost of far obstacles (the 64-far median minus the 1-far median, over 63)."""
    robot = load_robot_model()
    d = robot.model.createData()
    pin.framesForwardKinematics(robot.model, d, Q0)
    tip = d.oMf[robot.model.getFrameId(robot.tip_frame)].translation.copy()
    loops = {(p, n): Loop(robot, p, n, tip) for p in PLACEMENTS for n in COUNTS}
    for _ in range(max(repetitions // block, 1)):
        for loop in loops.values():
            for _ in range(block):
                loop.step()
    out: dict = {"repetitions": repetitions, "block": block}
    for (p, n), loop in loops.items():
        tick, floor = stats(loop.tick), stats(loop.floor)
        out.setdefault(p, {})[str(n)] = {"tick": tick, "floor": floor, "fallbacks": loop.fallbacks,
                                         "ratio": tick["median_us"] / floor["median_us"]}
    far = out["far"]
    out["far_per_obstacle_us"] = (far["64"]["tick"]["median_us"]
                                  - far["1"]["tick"]["median_us"]) / 63.0
    out["worst_p99_us"] = max(out[p][str(n)]["tick"]["p99_us"] for p in PLACEMENTS for n in COUNTS)
    return out


def table(r: dict) -> list[str]:
    """The markdown rows of a measure() result."""
    L = ["| obstacles | placement | tick median / p99 [µs] | floor: library calls [µs] | "
         "tick / floor (medians) | fallbacks |", "|---|---|---|---|---|---|"]
    for p in PLACEMENTS:
        for n in COUNTS:
            c = r[p][str(n)]
            fb = ", ".join(f"{k} {v}" for k, v in sorted(c["fallbacks"].items()))
            L.append(f"| {n} | {p.replace('_', ' ')} | {fmt(c['tick'])} | {fmt(c['floor'])} | "
                     f"{c['ratio']:.2f}× | {fb} |")
    L.append(f"| | a far obstacle's cost: (64 far - 1 far) / 63 | "
             f"{r['far_per_obstacle_us']:.1f} µs each | | | |")
    return L


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repetitions", type=int, default=1500, help="timed ticks per configuration")
    ap.add_argument("--block", type=int, default=50, help="ticks per turn")
    args = ap.parse_args(argv)
    print("\n".join(table(measure(args.repetitions, args.block))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
