"""The random scenes of the study (``montecarlo``): Table I's E2 with its jump, sphere, sinusoid
and safety distance drawn from a seeded distribution, on the LWR and on the Panda.

A scene is drawn by :func:`draw` from ``numpy.random.default_rng([seed, index])`` (the same scene
on every machine and in any order) and becomes a scenario document by :func:`scenario_document`:
the robot's E2 file (:data:`BASES`: ``e2_onto_tool.yaml``, ``e2_panda.yaml``) with these keys
replaced, then read and validated like any scenario file (:func:`scene_scenario`).

The rule (every draw uniform and independent; times on the 10 ms MPC grid, lengths to 0.1 mm):

- robot: the Panda with probability :data:`PANDA_SHARE`, else the LWR (the Panda's mesh
  collision model makes its runs about 2.3 times as long);
- the sinusoid x_ref(t) = c + A sin(2π f t) e (c the task frame at q0, e the file's axis, +y):
  A ∈ [0.10, 0.18] m, f ∈ [0.15, 0.30] Hz (Table I: 0.15 m, 0.2 Hz; peak tool speed ≤ 0.34 m/s);
- the safety distance d_safe ∈ [20, 40] mm (Table I: 30), the sphere's radius r ∈ [30, 70] mm
  (Table I: 50);
- the sphere's side of the path: −e (Table I's) or +e, each with probability 1/2 (the
  smoother's ``obstacle_sides`` along e: the robot's side, the other one);
- the jump at t_j ∈ [1.55, 2.05] s: after the metrics window's start at 1 s, and after N_T =
  1.5 s, so that it enters the smoother's preview after the start and is announced the full N_T
  ahead, as in Table I (a jump already in the first preview starts the smoothed sphere at its
  landing point at t = 0, which the tool may be passing: 7 of 1000 scenes of an earlier rule with
  t_j from 1.3 s ran on slack for 1.2 s and went 65–89 mm into the obstacle). With f, the
  reference's phase at the jump is 84°–221°: the turn at +A, then the tool moving fastest
  through c, so with the two sides the sphere lands by a tool at its turn nearest to it (Table
  I's case), moving towards it, or moving away. It leaves at t_j + h, h ∈ [0.25, 0.45] s (Table
  I: 2 s); the run ends 0.4 s after it leaves (the smoothed rows' release peak comes within
  0.4 s: Table I's at 0.18–0.38 s). Shorter than Table I's 8 s so that 200 scenes of eight runs
  fit in ten minutes on two cores;
- where it lands: beside the tool's reference at the jump, on its side, offset across e by
  (u_x, u_z) ∈ [−20, 20]² mm (world x, z), its surface δ ∈ [3 mm, d_safe] from the robot as the
  robot is at q0 moved by x_ref(t_j) − c (Table I: 7.9 mm): inside the safety distance, so the
  avoidance row binds at once, and never inside the robot, so the QP stays feasible. The
  centre's distance s along e from the reference is solved for δ on the robot's own collision
  model (:func:`landing_offset`, bisection on coal's distance);
- where it waits (before the jump and after it leaves): the same cross offset, A + s + m along e
  from c on its side, m ∈ [0.10, 0.15] m (Table I: 0.125): farther than m + δ from the tool's
  whole path.
"""


from __future__ import annotations

import copy
import functools
import math
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import yaml

from smooth_constraint_control.contract.paths import config_path
from smooth_constraint_control.contract.scenario import Scenario
from smooth_constraint_control.models.obstacle_distance import RobotObstacleDistance
from smooth_constraint_control.models.robot_model import RobotModel, shared_robot_model
from smooth_constraint_control.system.run_config import scenario_for_run

#: The E2 scenario file each robot's scenes start from.
BASES = {"lwr": "e2_onto_tool.yaml", "panda": "e2_panda.yaml"}
PANDA_SHARE = 0.1
OBSTACLE = "obstacle_1"
RANGES = {"amplitude": (0.10, 0.18), "frequency": (0.15, 0.30), "safety_distance": (0.020, 0.040),
          "radius": (0.030, 0.070), "jump_time": (1.55, 2.05), "hold": (0.25, 0.45),
          "cross_x": (-0.020, 0.020), "cross_z": (-0.020, 0.020), "wait_margin": (0.10, 0.15)}
MIN_LANDING_GAP = 0.003       # δ's lower end [m]
TAIL = 0.4                    # run length after the sphere leaves [s]


@dataclass(frozen=True)
class Scene:
    """One drawn scene (the rule: the module docstring). Lengths [m], times [s]."""

    seed: int
    index: int
    robot: str
    side: int               # the sphere's side of the path along e: -1 (Table I's) or +1
    amplitude: float
    frequency: float
    safety_distance: float
    radius: float
    jump_time: float
    hold: float
    landing_gap: float
    cross_x: float
    cross_z: float
    wait_margin: float

    @property
    def key(self) -> str:
        return f"s{self.seed}_{self.index:05d}"

    @property
    def duration(self) -> float:
        return round(self.jump_time + self.hold + TAIL, 3)

    def to_dict(self) -> dict:
        return asdict(self)


def _uniform(rng: np.random.Generator, name: str, digits: int) -> float:
    lo, hi = RANGES[name]
    return round(float(rng.uniform(lo, hi)), digits)


def draw(seed: int, index: int) -> Scene:
    """Scene ``index`` of the study seeded ``seed`` (its own generator: independent of the others)."""
    rng = np.random.default_rng([seed, index])
    robot = "panda" if rng.uniform() < PANDA_SHARE else "lwr"
    side = -1 if rng.uniform() < 0.5 else 1
    d_safe = _uniform(rng, "safety_distance", 4)
    return Scene(seed, index, robot, side, amplitude=_uniform(rng, "amplitude", 4),
                 frequency=_uniform(rng, "frequency", 3), safety_distance=d_safe,
                 radius=_uniform(rng, "radius", 4), jump_time=_uniform(rng, "jump_time", 2),
                 hold=_uniform(rng, "hold", 2),
                 landing_gap=round(float(rng.uniform(MIN_LANDING_GAP, d_safe)), 4),
                 cross_x=_uniform(rng, "cross_x", 4), cross_z=_uniform(rng, "cross_z", 4),
                 wait_margin=_uniform(rng, "wait_margin", 4))


def scenes(seed: int, count: int) -> list[Scene]:
    return [draw(seed, i) for i in range(count)]


@functools.lru_cache(maxsize=None)
def _base(robot: str) -> tuple[dict, Scenario, RobotModel]:
    """The robot's base file (document, scenario) and its model (once per process)."""
    name = BASES[robot]
    scenario = scenario_for_run(name)
    return (yaml.safe_load(config_path(name).read_text()), scenario,
            shared_robot_model(scenario.robot, str(scenario.path)))


def landing_offset(robot: RobotModel, q0: np.ndarray, frame: str, axis: np.ndarray,
                   cross: np.ndarray, radius: float, gap: float) -> float:
    """s such that a sphere of ``radius`` centred at frame(q0) + cross + s·axis is ``gap`` from
    the robot at q0 (coal's signed distance; bisection to 0.01 mm)."""
    metric = RobotObstacleDistance(robot)
    tip = robot.frame_position(q0, frame)

    def clearance(s: float) -> float:
        return metric.closest(q0, tip + cross + s * axis, [radius]) - gap

    lo, hi = 0.0, 1.0
    if clearance(lo) >= 0 or clearance(hi) <= 0:
        raise ValueError(f"no landing point {gap} m from the robot along {axis} from {frame}")
    while hi - lo > 1e-5:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if clearance(mid) < 0 else (lo, mid)
    return hi


def scenario_document(scene: Scene) -> dict:
    """The scene as a scenario file's document (its robot's E2 file with the drawn keys)."""
    doc, base, robot = _base(scene.robot)
    doc = copy.deepcopy(doc)                          # the base's key order kept
    ctrl = doc["controller"]
    frame = doc["robot"]["task_frame"]
    axis = np.asarray(ctrl["sinusoid_axis"], float)
    axis = axis / np.linalg.norm(axis)
    cross = np.array([scene.cross_x, 0.0, scene.cross_z])
    cross -= axis * (cross @ axis)                      # across e only
    side = scene.side * axis
    s = landing_offset(robot, base.q0, frame, side, cross, scene.radius, scene.landing_gap)
    shift = scene.amplitude * math.sin(2 * math.pi * scene.frequency * scene.jump_time)
    land = shift * axis + cross + s * side
    wait = cross + (scene.amplitude + s + scene.wait_margin) * side

    def at(t: float, offset: np.ndarray) -> dict:
        return {"t": float(t), "position": {"relative_to": frame,
                                            "offset": [round(float(v), 5) for v in offset]}}

    doc["name"] = f"study_{scene.key}"
    doc["duration"] = scene.duration
    ctrl.update(sinusoid_amplitude=scene.amplitude, sinusoid_frequency=scene.frequency,
                safety_distance=scene.safety_distance)
    sides = list(doc["smoother"]["obstacle_sides"])
    sides[int(np.argmax(np.abs(axis)))] = -scene.side         # the robot's side along e
    doc["smoother"]["obstacle_sides"] = sides
    doc["world"]["obstacles"] = {OBSTACLE: {"radius": scene.radius}}
    doc["schedules"]["obstacles"] = {OBSTACLE: [
        at(0.0, wait), at(scene.jump_time, land),
        at(round(scene.jump_time + scene.hold, 2), wait)]}
    return doc


def scene_scenario(scene: Scene) -> Scenario:
    """The scene's validated scenario (its document read like any scenario file)."""
    with tempfile.TemporaryDirectory(prefix="scene-") as tmp:
        path = Path(tmp) / f"{scene.key}.yaml"
        path.write_text(yaml.safe_dump(scenario_document(scene), sort_keys=False))
        return scenario_for_run(path)
