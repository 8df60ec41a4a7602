"""Reading a scenario file: YAML → a validated :class:`~.scenario.Scenario` (layout: ``scenario.py``).

Two depths: :func:`read_scenario_header` reads what every node must agree on (run length,
timing, obstacle ids and radii, force-bound ids) without the robot model; :func:`load_scenario`
reads everything, resolving ``{relative_to: FRAME, offset: ...}`` positions and checking the start
against a robot given as a :class:`ScenarioRobot` (``models.robot_model.RobotModel`` is one), so
this module imports no Pinocchio.

Errors are :class:`~.errors.ConfigError` and name the file and the key
(``config/x.yaml: schedules.force_limits.contact_normal[2].t: ...``): missing or unknown keys,
wrong types, non-positive durations, unsorted times, unknown ids, a start outside the joint limits,
an obstacle that starts inside the robot.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol, Sequence

import numpy as np
import yaml

from .errors import ConfigError
from .paths import config_path
from .scenario import (DEFAULT_SCENARIO, DT, MPC_STEP, NS, PREVIEW_HORIZON, BoxSpec, ObstacleSpec,
                       RobotSpec, Scenario, ScenarioHeader, Schedule, frozen_array, horizon_problem,
                       to_ns)

# The obstacle must be at least this far from every robot collision primitive at t = 0 [m].
START_CLEARANCE = 0.0

_TOP_KEYS = {"name", "duration", "dt", "mpc_step", "preview_horizon", "robot", "controller",
             "smoother", "world", "schedules"}
_REQUIRED = ("name", "duration", "robot")
_ROBOT_KEYS = {"q0", "qd0", "description", "mesh_paths", "locked_joints", "task_frame",
               "contact_frames"}
#: description forms that are not file paths (resolved by models.robot_description)
_NOT_A_PATH = ("package://", "file://", "example-robot-data:")


class ScenarioRobot(Protocol):
    """What loading a scenario needs of the robot model."""

    name: str
    nv: int
    joint_names: Sequence[str]
    limits: object            # .q_min, .q_max, .qd_max arrays in joint order

    def has_frame(self, frame: str) -> bool: ...

    def frame_position(self, q: np.ndarray, frame: str) -> np.ndarray: ...

    def sphere_distances(self, q: np.ndarray, centre: np.ndarray,
                         radius: float) -> list[tuple[str, float]]: ...


class _Reader:
    """Typed access to the YAML tree; every error names the file and the dotted key."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, key: str, why: str) -> ConfigError:
        return ConfigError(f"{self.path}: {key}: {why}" if key else f"{self.path}: {why}")

    def mapping(self, node, key: str) -> dict:
        if not isinstance(node, dict):
            raise self.fail(key, f"expected a mapping, got {type(node).__name__}")
        return node

    def keys(self, node: dict, key: str, allowed: set, required=()) -> None:
        for k in required:
            if k not in node:
                raise self.fail(f"{key}.{k}" if key else k, "missing key")
        unknown = sorted(set(map(str, node)) - allowed)
        if unknown:
            raise self.fail(key or "(top level)", f"unknown key(s) {unknown}; known: {sorted(allowed)}")

    def number(self, value, key: str, *, positive=False, nonnegative=False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
            raise self.fail(key, f"expected a finite number, got {value!r}")
        if positive and value <= 0:
            raise self.fail(key, f"must be > 0, got {value}")
        if nonnegative and value < 0:
            raise self.fail(key, f"must be >= 0 (negative time or duration), got {value}")
        return float(value)

    def vector(self, value, key: str, n: int) -> np.ndarray:
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise self.fail(key, f"expected a list of {n} numbers, got {value!r}")
        return np.array([self.number(v, f"{key}[{i}]") for i, v in enumerate(value)])


def _open(path: str | Path) -> tuple[_Reader, dict]:
    try:
        p = config_path(str(path))
    except FileNotFoundError as exc:
        raise ConfigError(f"scenario {path}: {exc}") from None
    if not p.is_file():
        raise ConfigError(f"{p}: scenario file not found")
    r = _Reader(p)
    try:
        doc = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise r.fail("", f"malformed YAML: {exc}") from None
    doc = r.mapping(doc, "(top level)")
    r.keys(doc, "", _TOP_KEYS, required=_REQUIRED)
    return r, doc


def _header(r: _Reader, doc: dict) -> ScenarioHeader:
    name = doc["name"]
    if not isinstance(name, str) or not name:
        raise r.fail("name", f"expected a non-empty string, got {name!r}")
    duration = r.number(doc["duration"], "duration", positive=True)
    dt = r.number(doc.get("dt", DT), "dt", positive=True)
    T = r.number(doc.get("mpc_step", MPC_STEP), "mpc_step", positive=True)
    preview_horizon = r.number(doc.get("preview_horizon", PREVIEW_HORIZON), "preview_horizon",
                               positive=True)
    dt_ns = to_ns(dt)
    if dt_ns <= 0:
        raise r.fail("dt", f"too small: {dt}")
    for key, v in (("duration", duration), ("mpc_step", T)):
        if to_ns(v) % dt_ns:
            raise r.fail(key, f"{v} s is not a multiple of dt = {dt} s")
    if horizon_problem(preview_horizon, T):
        raise r.fail("preview_horizon", horizon_problem(preview_horizon, T))
    world = r.mapping(doc.get("world") or {}, "world")
    r.keys(world, "world", {"box", "obstacles"})
    radii = {}
    for oid, spec in r.mapping(world.get("obstacles") or {}, "world.obstacles").items():
        key = f"world.obstacles.{oid}"
        spec = r.mapping(spec, key)
        r.keys(spec, key, {"radius"}, required=("radius",))
        radii[str(oid)] = r.number(spec["radius"], f"{key}.radius", positive=True)
    sched = r.mapping(doc.get("schedules") or {}, "schedules")
    r.keys(sched, "schedules", {"obstacles", "force_limits"})
    bounds = r.mapping(sched.get("force_limits") or {}, "schedules.force_limits")
    return ScenarioHeader(r.path, name, duration, dt, T, preview_horizon, tuple(radii),
                          tuple(radii.values()), tuple(str(b) for b in bounds), _robot(r, doc))


def _text(r: _Reader, value, key: str, *, empty: bool = True) -> str:
    if not isinstance(value, str) or (not empty and not value):
        raise r.fail(key, f"expected a{'' if empty else ' non-empty'} string, got {value!r}")
    return value


def _texts(r: _Reader, value, key: str) -> tuple[str, ...]:
    if not isinstance(value, list):
        raise r.fail(key, f"expected a list of names, got {value!r}")
    return tuple(_text(r, v, f"{key}[{i}]", empty=False) for i, v in enumerate(value))


def _from_here(r: _Reader, value: str) -> str:
    """A relative file path of the scenario as an absolute one from its folder (if it is there)."""
    if not value or value.startswith(_NOT_A_PATH) or Path(value).expanduser().is_absolute():
        return value
    here = r.path.parent / value
    return str(here.resolve()) if here.exists() else value


def _robot(r: _Reader, doc: dict) -> RobotSpec:
    """The robot section but the start (q0, qd0: :func:`_start`, which needs the model)."""
    rob = r.mapping(doc["robot"], "robot")
    r.keys(rob, "robot", _ROBOT_KEYS, required=("q0",))
    locked = r.mapping(rob.get("locked_joints") or {}, "robot.locked_joints")
    return RobotSpec(
        description=_from_here(r, _text(r, rob.get("description", ""), "robot.description")),
        mesh_paths=tuple(_from_here(r, p) for p in _texts(r, rob.get("mesh_paths", []),
                                                          "robot.mesh_paths")),
        locked_joints=tuple(f"{j}={r.number(v, f'robot.locked_joints.{j}')!r}"
                            for j, v in locked.items()),
        task_frame=_text(r, rob.get("task_frame", ""), "robot.task_frame"),
        contact_frames=_texts(r, rob.get("contact_frames", []), "robot.contact_frames"))


def read_scenario_header(path: str | Path = DEFAULT_SCENARIO) -> ScenarioHeader:
    """The run length, timing, obstacles and force bounds of a scenario file (no robot needed)."""
    return _header(*_open(path))


# -- the parts that need the robot -----------------------------------------------------------------
def _position(r: _Reader, value, key: str, robot: ScenarioRobot, q0: np.ndarray) -> np.ndarray:
    if isinstance(value, dict):
        r.keys(value, key, {"relative_to", "offset"}, required=("relative_to",))
        frame = value["relative_to"]
        if not isinstance(frame, str) or not robot.has_frame(frame):
            raise r.fail(f"{key}.relative_to", f"unknown frame {frame!r} of robot '{robot.name}'")
        offset = r.vector(value.get("offset", [0.0, 0.0, 0.0]), f"{key}.offset", 3)
        return robot.frame_position(q0, frame) + offset
    return r.vector(value, key, 3)


def _resolve_overrides(r: _Reader, node, key: str, robot: ScenarioRobot, q0: np.ndarray) -> dict:
    """Parameter overrides; ``{relative_to, offset}`` values become world positions (lists)."""
    if node is None:
        return {}
    out = {}
    for name, value in r.mapping(node, key).items():
        if isinstance(value, dict) and "relative_to" in value:
            value = [float(x) for x in _position(r, value, f"{key}.{name}", robot, q0)]
        elif isinstance(value, dict):
            raise r.fail(f"{key}.{name}", "a parameter value must be a scalar, a list or a position")
        out[str(name)] = value
    return out


def _schedule(r: _Reader, entries, key: str, value_of) -> Schedule:
    if not isinstance(entries, list) or not entries:
        raise r.fail(key, "expected a non-empty list of {t: ..., ...} entries")
    times, values = [], []
    for j, e in enumerate(entries):
        ek = f"{key}[{j}]"
        e = r.mapping(e, ek)
        if "t" not in e:
            raise r.fail(f"{ek}.t", "missing key")
        t = r.number(e["t"], f"{ek}.t", nonnegative=True)
        t_ns = to_ns(t)
        if j == 0 and t_ns != 0:
            raise r.fail(f"{ek}.t", f"a schedule starts at t: 0.0, got {t}")
        if times and t_ns <= times[-1]:
            raise r.fail(f"{ek}.t", f"times must increase strictly ({t} after {times[-1] / NS})")
        times.append(t_ns)
        values.append(value_of(e, ek))
    return Schedule(tuple(times), frozen_array(values))


def _start(r: _Reader, doc: dict, robot: ScenarioRobot) -> tuple[np.ndarray, np.ndarray]:
    rob = r.mapping(doc["robot"], "robot")
    n = robot.nv
    q0 = r.vector(rob["q0"], "robot.q0", n)
    qd0 = r.vector(rob.get("qd0", [0.0] * n), "robot.qd0", n)
    lim = robot.limits
    for i, jn in enumerate(robot.joint_names):
        if not lim.q_min[i] <= q0[i] <= lim.q_max[i]:
            raise r.fail(f"robot.q0[{i}]", f"{jn} = {q0[i]} rad is outside its limits "
                                           f"[{lim.q_min[i]}, {lim.q_max[i]}]")
        if abs(qd0[i]) > lim.qd_max[i]:
            raise r.fail(f"robot.qd0[{i}]", f"{jn} = {qd0[i]} rad/s exceeds its limit {lim.qd_max[i]}")
    return q0, qd0


def _box(r: _Reader, world: dict, robot: ScenarioRobot, q0: np.ndarray) -> BoxSpec | None:
    if world.get("box") is None:
        return None
    b = r.mapping(world["box"], "world.box")
    r.keys(b, "world.box", {"top_center", "half_size", "quat"}, required=("top_center", "half_size"))
    half = r.vector(b["half_size"], "world.box.half_size", 3)
    if np.any(half <= 0):
        raise r.fail("world.box.half_size", f"must be > 0, got {half.tolist()}")
    quat = r.vector(b.get("quat", [1.0, 0.0, 0.0, 0.0]), "world.box.quat", 4)
    if abs(np.linalg.norm(quat) - 1.0) > 1e-6:
        raise r.fail("world.box.quat", f"not a unit quaternion: {quat.tolist()}")
    top = _position(r, b["top_center"], "world.box.top_center", robot, q0)
    probe = BoxSpec(frozen_array(np.zeros(3)), frozen_array(half), frozen_array(quat))
    return BoxSpec(frozen_array(top - half[2] * probe.normal), frozen_array(half), frozen_array(quat))


def _obstacles(r: _Reader, header: ScenarioHeader, sched: dict, robot: ScenarioRobot,
               q0: np.ndarray) -> tuple[ObstacleSpec, ...]:
    obs_sched = r.mapping(sched.get("obstacles") or {}, "schedules.obstacles")
    for oid in obs_sched:
        if str(oid) not in header.obstacle_ids:
            raise r.fail(f"schedules.obstacles.{oid}",
                         f"unknown obstacle id (world.obstacles declares {sorted(header.obstacle_ids)})")
    obstacles = []
    for oid, radius in zip(header.obstacle_ids, header.obstacle_radii):
        key = f"schedules.obstacles.{oid}"
        if oid not in obs_sched:
            raise r.fail(key, "missing key: every obstacle of world.obstacles needs a schedule")

        def pos_of(e, ek):
            r.keys(e, ek, {"t", "position"}, required=("position",))
            return _position(r, e["position"], f"{ek}.position", robot, q0)

        obstacles.append(ObstacleSpec(oid, radius, _schedule(r, obs_sched[oid], key, pos_of)))
    return tuple(obstacles)


def _force_limits(r: _Reader, sched: dict) -> dict[str, Schedule]:
    out = {}
    for bid, entries in r.mapping(sched.get("force_limits") or {}, "schedules.force_limits").items():
        def value_of(e, ek):
            r.keys(e, ek, {"t", "value"}, required=("value",))
            return [r.number(e["value"], f"{ek}.value", nonnegative=True)]

        out[str(bid)] = _schedule(r, entries, f"schedules.force_limits.{bid}", value_of)
    return out


def _check_obstacles_clear_of_robot(r: _Reader, scenario: Scenario, robot: ScenarioRobot) -> None:
    """Each obstacle at t = 0 must not overlap any robot collision primitive at q0."""
    for obs in scenario.obstacles:
        for geometry, d in robot.sphere_distances(scenario.q0, obs.schedule.values[0], obs.radius):
            if d <= START_CLEARANCE:
                raise r.fail(f"schedules.obstacles.{obs.id}[0].position",
                             f"obstacle '{obs.id}' starts inside the robot (overlaps {geometry} at "
                             f"q0, distance {d:.4f} m)")


def load_scenario(path: str | Path, robot: ScenarioRobot) -> Scenario:
    """Read and validate a scenario file (a name in ``config/`` or a path) for ``robot`` (the
    model of its ``robot:`` section, whose frames ``models.robot_model.scenario_robot_model``
    checked when it loaded it); ConfigError if bad."""
    r, doc = _open(path)
    header = _header(r, doc)
    q0, qd0 = _start(r, doc, robot)
    controller = _resolve_overrides(r, doc.get("controller"), "controller", robot, q0)
    smoother = _resolve_overrides(r, doc.get("smoother"), "smoother", robot, q0)
    world = r.mapping(doc.get("world") or {}, "world")
    sched = r.mapping(doc.get("schedules") or {}, "schedules")
    scenario = Scenario(r.path, header.name, header.duration, header.dt, header.mpc_step,
                        header.preview_horizon, frozen_array(q0), frozen_array(qd0), controller,
                        smoother, _box(r, world, robot, q0),
                        _obstacles(r, header, sched, robot, q0), _force_limits(r, sched),
                        header.robot)
    _check_obstacles_clear_of_robot(r, scenario, robot)
    return scenario
