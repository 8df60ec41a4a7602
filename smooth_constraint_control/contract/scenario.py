"""Scenarios: a YAML file in ``config/`` → a validated :class:`Scenario` → previews every MPC step.

A scenario holds everything that defines a run (``config/e1_force.yaml``, ``config/e2_obstacle.yaml``,
``config/e2_floor.yaml``); a new scenario needs no code. Layout (``?`` = optional)::

    name: e2_obstacle
    duration: 8.0            # run length [s]
    dt: 0.001                # control / simulation step [s]
    mpc_step: 0.01           # MPC step T [s], a multiple of dt
    preview_horizon: 1.5     # N_T [s], a multiple of mpc_step
    robot:
      q0: [...]              # initial joint positions [rad], URDF joint order, inside the limits
      qd0?: [...]            # initial joint velocities [rad/s] (default 0)
    controller?: {name: value}   # whole_body_controller parameter overrides (free-form)
    smoother?: {name: value}     # constraint_smoother parameter overrides (free-form)
    world?:
      box?: {top_center: POS, half_size: [hx, hy, hz], quat?: [w, x, y, z]}
      obstacles?: {id: {radius: r}}
    schedules?:
      obstacles?: {id: [{t: 0.0, position: POS}, {t: 3.8, position: POS}, ...]}
      force_limits?: {id: [{t: 0.0, value: 50.0}, {t: 5.0, value: 12.0}, ...]}

POS is either ``[x, y, z]`` in the world (base) frame or ``{relative_to: FRAME, offset: [dx, dy, dz]}``:
the world position of the robot frame FRAME at q0 (Pinocchio forward kinematics) plus an offset in
world axes. The same form is resolved inside ``controller`` and ``smoother`` values, so the E2
sinusoid centre "tool_tip at q0" is computed at load time, never hard-coded.

Schedules are zero-order hold: the value of an entry holds from its time ``t`` until the next
entry's; each schedule starts at ``t: 0.0`` and its times increase strictly. The box's top face
(its local +z face, normal = local +z in the world) is the E1 contact surface.

Errors are :class:`~smooth_constraint_control.contract.errors.ConfigError` and name the file and the key
(``config/x.yaml: schedules.force_limits.contact_normal[2].t: ...``): missing or unknown keys,
wrong types, non-positive durations, unsorted times, unknown ids, a start outside the joint limits,
an obstacle that starts inside the robot (Pinocchio collision geometry + coal distance).

Time is kept in integer nanoseconds (step k is at ``k·dt_ns``), so a jump exactly on a grid
instant falls on that instant, never one step early or late through rounding.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import yaml

from .bounds import ForceLimitPreview, ObstaclePreview
from .errors import ConfigError
from .paths import config_path
from smooth_constraint_control.models.robot_model import RobotModel, load_robot_model

NS = 1_000_000_000
DEFAULT_SCENARIO = "e2_obstacle.yaml"
# The obstacle must be at least this far from every robot collision primitive at t = 0 [m].
START_CLEARANCE = 0.0

_TOP_KEYS = {"name", "duration", "dt", "mpc_step", "preview_horizon", "robot", "controller",
             "smoother", "world", "schedules"}
_REQUIRED = ("name", "duration", "dt", "mpc_step", "preview_horizon", "robot")


def to_ns(t: float) -> int:
    """Seconds → integer nanoseconds (the scenario's time base)."""
    return int(round(float(t) * NS))


def _ro(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Schedule:
    """Zero-order-hold schedule: ``values[j]`` holds on [times_ns[j], times_ns[j+1])."""

    times_ns: tuple[int, ...]
    values: np.ndarray  # (K, d)

    def index(self, t_ns: int) -> int:
        """Index of the entry in force at t_ns (the last whose time is <= t_ns)."""
        return max(int(np.searchsorted(self.times_ns, t_ns, side="right")) - 1, 0)

    def at(self, t_ns: int) -> np.ndarray:
        return self.values[self.index(t_ns)]

    def jumps_in(self, lo_ns: int, hi_ns: int) -> list[int]:
        """Entry times in the half-open interval (lo_ns, hi_ns]."""
        return [t for t in self.times_ns if lo_ns < t <= hi_ns]


@dataclass(frozen=True)
class BoxSpec:
    """Fixed rigid box; ``center`` is its centre, the top face (local +z) the contact surface."""

    center: np.ndarray     # (3,) world [m]
    half_size: np.ndarray  # (3,) [m]
    quat: np.ndarray       # (4,) (w, x, y, z) world orientation

    @property
    def rotation(self) -> np.ndarray:
        w, x, y, z = self.quat
        return np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ])

    @property
    def normal(self) -> np.ndarray:
        """Outward normal of the top face in the world frame."""
        return self.rotation[:, 2].copy()

    @property
    def top_center(self) -> np.ndarray:
        return self.center + self.half_size[2] * self.normal


@dataclass(frozen=True)
class ObstacleSpec:
    """A sphere obstacle: id, radius [m] and its centre schedule (K, 3) [m, world]."""

    id: str
    radius: float
    schedule: Schedule


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see the module docstring for the file layout)."""

    path: Path
    name: str
    duration: float
    dt: float
    mpc_step: float
    preview_horizon: float
    q0: np.ndarray
    qd0: np.ndarray
    controller: dict[str, Any] = field(default_factory=dict)
    smoother: dict[str, Any] = field(default_factory=dict)
    box: BoxSpec | None = None
    obstacles: tuple[ObstacleSpec, ...] = ()
    force_limits: dict[str, Schedule] = field(default_factory=dict)

    @property
    def dt_ns(self) -> int:
        return to_ns(self.dt)

    @property
    def n_steps(self) -> int:
        """Number of simulation steps of the run (t = 0 … duration - dt)."""
        return to_ns(self.duration) // self.dt_ns

    @property
    def mpc_every(self) -> int:
        """MPC step T in simulation steps."""
        return to_ns(self.mpc_step) // self.dt_ns

    @property
    def horizon_steps(self) -> int:
        """N = N_T / T, the number of MPC steps in the preview horizon."""
        return to_ns(self.preview_horizon) // to_ns(self.mpc_step)

    @property
    def obstacle_ids(self) -> tuple[str, ...]:
        return tuple(o.id for o in self.obstacles)

    @property
    def obstacle_radii(self) -> tuple[float, ...]:
        return tuple(o.radius for o in self.obstacles)

    @property
    def force_bound_ids(self) -> tuple[str, ...]:
        return tuple(self.force_limits)

    def check_overrides(self, section: str, known: Iterable[str]) -> dict[str, Any]:
        """The ``controller`` or ``smoother`` overrides, after checking every name is a parameter
        the node declares (``known``, e.g. the names of its PARAMS table): a misspelt override
        would otherwise be ignored silently by the node. ConfigError naming file and key."""
        overrides = {"controller": self.controller, "smoother": self.smoother}.get(section)
        if overrides is None:
            raise ValueError(f"section must be 'controller' or 'smoother', got {section!r}")
        known = set(known)
        for name in overrides:
            if name not in known:
                raise ConfigError(f"{self.path}: {section}.{name}: not a parameter of the node "
                                  f"(known: {sorted(known)})")
        return dict(overrides)


# -- loading -----------------------------------------------------------------------------------------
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


def _frame_position(robot: RobotModel, q0: np.ndarray, frame: str) -> np.ndarray:
    import pinocchio as pin

    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q0)
    return data.oMf[robot.frame_id(frame)].translation.copy()


def _position(r: _Reader, value, key: str, robot: RobotModel, q0: np.ndarray) -> np.ndarray:
    if isinstance(value, dict):
        r.keys(value, key, {"relative_to", "offset"}, required=("relative_to",))
        frame = value["relative_to"]
        if not isinstance(frame, str) or not robot.model.existFrame(frame):
            raise r.fail(f"{key}.relative_to", f"unknown frame {frame!r} of robot '{robot.name}'")
        offset = r.vector(value.get("offset", [0.0, 0.0, 0.0]), f"{key}.offset", 3)
        return _frame_position(robot, q0, frame) + offset
    return r.vector(value, key, 3)


def _resolve_overrides(r: _Reader, node, key: str, robot: RobotModel, q0: np.ndarray) -> dict:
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
    return Schedule(tuple(times), _ro(values))


def load_scenario(path: str | Path = DEFAULT_SCENARIO, robot: RobotModel | None = None) -> Scenario:
    """Read and validate a scenario file (a name in ``config/`` or a path); ConfigError if bad."""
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
    robot = robot if robot is not None else load_robot_model()

    name = doc["name"]
    if not isinstance(name, str) or not name:
        raise r.fail("name", f"expected a non-empty string, got {name!r}")
    duration = r.number(doc["duration"], "duration", positive=True)
    dt = r.number(doc["dt"], "dt", positive=True)
    T = r.number(doc["mpc_step"], "mpc_step", positive=True)
    NT = r.number(doc["preview_horizon"], "preview_horizon", positive=True)
    dt_ns, T_ns = to_ns(dt), to_ns(T)
    if dt_ns <= 0:
        raise r.fail("dt", f"too small: {dt}")
    for key, v in (("duration", duration), ("mpc_step", T)):
        if to_ns(v) % dt_ns:
            raise r.fail(key, f"{v} s is not a multiple of dt = {dt} s")
    if to_ns(NT) % T_ns:
        raise r.fail("preview_horizon", f"{NT} s is not a multiple of mpc_step = {T} s")

    rob = r.mapping(doc["robot"], "robot")
    r.keys(rob, "robot", {"q0", "qd0"}, required=("q0",))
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

    controller = _resolve_overrides(r, doc.get("controller"), "controller", robot, q0)
    smoother = _resolve_overrides(r, doc.get("smoother"), "smoother", robot, q0)

    world = r.mapping(doc.get("world") or {}, "world")
    r.keys(world, "world", {"box", "obstacles"})
    box = None
    if world.get("box") is not None:
        b = r.mapping(world["box"], "world.box")
        r.keys(b, "world.box", {"top_center", "half_size", "quat"}, required=("top_center", "half_size"))
        half = r.vector(b["half_size"], "world.box.half_size", 3)
        if np.any(half <= 0):
            raise r.fail("world.box.half_size", f"must be > 0, got {half.tolist()}")
        quat = r.vector(b.get("quat", [1.0, 0.0, 0.0, 0.0]), "world.box.quat", 4)
        if abs(np.linalg.norm(quat) - 1.0) > 1e-6:
            raise r.fail("world.box.quat", f"not a unit quaternion: {quat.tolist()}")
        top = _position(r, b["top_center"], "world.box.top_center", robot, q0)
        probe = BoxSpec(_ro(np.zeros(3)), _ro(half), _ro(quat))
        box = BoxSpec(_ro(top - half[2] * probe.normal), _ro(half), _ro(quat))

    radii = {}
    for oid, spec in r.mapping(world.get("obstacles") or {}, "world.obstacles").items():
        key = f"world.obstacles.{oid}"
        spec = r.mapping(spec, key)
        r.keys(spec, key, {"radius"}, required=("radius",))
        radii[str(oid)] = r.number(spec["radius"], f"{key}.radius", positive=True)

    sched = r.mapping(doc.get("schedules") or {}, "schedules")
    r.keys(sched, "schedules", {"obstacles", "force_limits"})
    obs_sched = r.mapping(sched.get("obstacles") or {}, "schedules.obstacles")
    for oid in obs_sched:
        if str(oid) not in radii:
            raise r.fail(f"schedules.obstacles.{oid}",
                         f"unknown obstacle id (world.obstacles declares {sorted(radii)})")
    obstacles = []
    for oid, radius in radii.items():
        key = f"schedules.obstacles.{oid}"
        if oid not in obs_sched:
            raise r.fail(key, "missing key: every obstacle of world.obstacles needs a schedule")

        def pos_of(e, ek):
            r.keys(e, ek, {"t", "position"}, required=("position",))
            return _position(r, e["position"], f"{ek}.position", robot, q0)

        obstacles.append(ObstacleSpec(oid, radius, _schedule(r, obs_sched[oid], key, pos_of)))

    force_limits = {}
    for bid, entries in r.mapping(sched.get("force_limits") or {}, "schedules.force_limits").items():
        key = f"schedules.force_limits.{bid}"

        def value_of(e, ek):
            r.keys(e, ek, {"t", "value"}, required=("value",))
            return [r.number(e["value"], f"{ek}.value", nonnegative=True)]

        force_limits[str(bid)] = _schedule(r, entries, key, value_of)

    scenario = Scenario(p, name, duration, dt, T, NT, _ro(q0), _ro(qd0), controller, smoother,
                        box, tuple(obstacles), force_limits)
    _check_obstacles_clear_of_robot(r, scenario, robot)
    return scenario


def _check_obstacles_clear_of_robot(r: _Reader, scenario: Scenario, robot: RobotModel) -> None:
    """Each obstacle at t = 0 must not overlap any robot collision primitive at q0 (coal distance)."""
    if not scenario.obstacles:
        return
    import coal
    import pinocchio as pin

    gmodel = robot.collision_model
    gdata = gmodel.createData()
    data = robot.model.createData()
    pin.updateGeometryPlacements(robot.model, data, gmodel, gdata, np.asarray(scenario.q0))
    for obs in scenario.obstacles:
        sphere = coal.Sphere(obs.radius)
        tf = coal.Transform3s(np.eye(3), obs.schedule.values[0])
        for g, oMg in zip(gmodel.geometryObjects, gdata.oMg):
            res = coal.DistanceResult()
            d = coal.distance(g.geometry, coal.Transform3s(oMg.rotation, oMg.translation), sphere, tf,
                              coal.DistanceRequest(), res)
            if d <= START_CLEARANCE:
                raise r.fail(f"schedules.obstacles.{obs.id}[0].position",
                             f"obstacle '{obs.id}' starts inside the robot (overlaps {g.name} at q0, "
                             f"distance {d:.4f} m)")


# -- playback ----------------------------------------------------------------------------------------
class ScenarioPlayer:
    """The scenario's schedules at step k, and the previews over [t_k, t_k + N_T] every MPC step.

    Previews are zero-order-hold breakpoints (DESIGN.md, docs/lockstep_protocol.md): point 0 at
    offset 0 holds the value in force at t_k; every schedule entry whose time lies in
    (t_k, t_k + N_T] adds a point at its exact offset (a jump between two grid instants is a point
    at the jump); the last point holds to the end of the horizon. All bounds (resp. obstacles) of
    a preview share its breakpoints: the union of their entry times.
    """

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self._dt_ns = scenario.dt_ns
        self._horizon_ns = to_ns(scenario.preview_horizon)
        self._every = scenario.mpc_every

    def t_ns(self, k: int) -> int:
        return k * self._dt_ns

    def time(self, k: int) -> float:
        """Sim time of step k [s]."""
        return self.t_ns(k) / NS

    def is_mpc_step(self, k: int) -> bool:
        return k % self._every == 0

    def obstacle_positions(self, k: int) -> np.ndarray:
        """(n, 3) obstacle centres in force at step k."""
        return np.array([o.schedule.at(self.t_ns(k)) for o in self.scenario.obstacles]).reshape(-1, 3)

    def force_limits(self, k: int) -> np.ndarray:
        """(n,) raw f_max in force at step k."""
        return np.array([s.at(self.t_ns(k))[0] for s in self.scenario.force_limits.values()])

    def _breakpoints(self, schedules, t0: int) -> list[int]:
        hi = t0 + self._horizon_ns
        pts = {t0}
        for s in schedules:
            pts.update(s.jumps_in(t0, hi))
        return sorted(pts)

    def force_preview(self, k: int) -> ForceLimitPreview:
        t0 = self.t_ns(k)
        scheds = list(self.scenario.force_limits.values())
        bps = self._breakpoints(scheds, t0)
        values = np.array([[s.at(t)[0] for s in scheds] for t in bps]).reshape(len(bps), len(scheds))
        return ForceLimitPreview(t0 / NS, self.scenario.force_bound_ids,
                                 np.array([(t - t0) / NS for t in bps]), values)

    def obstacle_preview(self, k: int) -> ObstaclePreview:
        t0 = self.t_ns(k)
        scheds = [o.schedule for o in self.scenario.obstacles]
        bps = self._breakpoints(scheds, t0)
        pos = np.array([[s.at(t) for s in scheds] for t in bps]).reshape(len(bps), len(scheds), 3)
        return ObstaclePreview(t0 / NS, self.scenario.obstacle_ids,
                               np.array([(t - t0) / NS for t in bps]), pos)

