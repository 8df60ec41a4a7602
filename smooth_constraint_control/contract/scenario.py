"""Scenarios as values: what a YAML file in ``config/`` defines (``scenario_file.py`` reads it).

A scenario holds everything that defines a run (``config/e1_force.yaml``, ``config/e2_obstacle.yaml``,
``config/e2_floor.yaml``); a new scenario needs no code. Layout (``?`` = optional)::

    name: e2_obstacle
    duration: 8.0            # run length [s]
    dt?: 0.001               # control / simulation step [s]            (default DT)
    mpc_step?: 0.01          # MPC step T [s], a multiple of dt          (default MPC_STEP)
    preview_horizon?: 1.5    # N_T [s], a multiple of mpc_step           (default PREVIEW_HORIZON)
    robot:
      description?: ""       # the URDF: a path (from this file's folder), file:// or package://
                             # URI, example-robot-data:<name>; "" = the package's KUKA LWR 4+
      mesh_paths?: [...]     # folders holding the packages of its package:// meshes
      locked_joints?: {joint: position}   # joints held at a position (removed from q; welded)
      task_frame?: FRAME     # the frame of the task (and of `relative_to`); "" = the URDF's tip
      contact_frames?: [FRAME, ...]       # the frames in contact (E1); default [task_frame]
      q0: [...]              # initial joint positions [rad], URDF joint order, inside the limits
      qd0?: [...]            # initial joint velocities [rad/s] (default 0)
    controller?: {name: value}   # whole_body_controller parameter overrides
    smoother?: {name: value}     # constraint_smoother parameter overrides
    world?:
      box?: {top_center: POS, half_size: [hx, hy, hz], quat?: [w, x, y, z]}
      obstacles?: {id: {radius: r}}
    schedules?:
      obstacles?: {id: [{t: 0.0, position: POS}, {t: 3.8, position: POS}, ...]}
      force_limits?: {id: [{t: 0.0, value: 50.0}, {t: 5.0, value: 12.0}, ...]}

POS is either ``[x, y, z]`` in the world (base) frame or ``{relative_to: FRAME, offset: [dx, dy, dz]}``:
the world position of the robot frame FRAME at q0 plus an offset in world axes. The same form is
resolved inside ``controller`` and ``smoother`` values.

The scenario's timing (dt, mpc_step, preview_horizon), its obstacles (ids, radii), its force
bounds (ids) and its robot (:class:`RobotSpec`: the description, mesh paths, locked joints, task
and contact frames) are written here once (:class:`ScenarioHeader`): the launcher hands them to
every node, and a node's parameter that disagrees with them refuses to start. They are not node
parameters a scenario section may set. A node without a scenario file takes them from its own
parameters (:func:`standalone_scenario` is the sim's world then: the robot alone).

Schedules are zero-order hold: the value of an entry holds from its time ``t`` until the next
entry's; each schedule starts at ``t: 0.0`` and its times increase strictly. The box's top face
(its local +z face, normal = local +z in the world) is the E1 contact surface. Time is kept in
integer nanoseconds (step k is at ``k·dt_ns``), so a jump exactly on a grid instant falls on that
instant, never one step early or late through rounding.
"""

from __future__ import annotations

import bisect
import math
import sys

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from .errors import ConfigError

NS = 1_000_000_000
DEFAULT_SCENARIO = "e2_obstacle.yaml"
#: The paper's timing (§IV): control step dt = 1 ms, MPC step T = 10 ms, horizon N_T = 1.5 s,
#: the values of a scenario that does not set its own.
DT = 0.001
MPC_STEP = 0.01
PREVIEW_HORIZON = 1.5


def to_ns(t: float) -> int:
    """Seconds → integer nanoseconds (the scenario's time base)."""
    return int(round(float(t) * NS))


#: the shortest preview horizon the MPCs take, in MPC steps (N ≥ 4: the obstacle MPC's
#: third-order chain needs its first three inputs free of the fixed initial state)
MIN_HORIZON_STEPS = 4


def horizon_problem(preview_horizon: float, mpc_step: float) -> str:
    """Why N_T is not a preview horizon of MPC steps T ("" if it is): the one check of N_T, for
    the scenario's ``preview_horizon`` and the smoother's parameter alike."""
    h_ns, t_ns = to_ns(preview_horizon), to_ns(mpc_step)
    if t_ns > 0 and h_ns % t_ns == 0 and h_ns // t_ns >= MIN_HORIZON_STEPS:
        return ""
    return (f"{preview_horizon} s is not a multiple (>= {MIN_HORIZON_STEPS}) of mpc_step = "
            f"{mpc_step} s")


def horizon_steps(preview_horizon: float, mpc_step: float) -> int:
    """N = N_T / T, the number of MPC steps in the preview horizon (the one computation of N,
    for a scenario and the smoother alike; :func:`horizon_problem` checks that it is whole)."""
    return to_ns(preview_horizon) // to_ns(mpc_step)


def frozen_array(a) -> np.ndarray:
    """A read-only float copy of ``a``."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


class _Timing:
    """The step counts of a run from its ``duration``, ``dt``, ``mpc_step``, ``preview_horizon``."""

    @property
    def dt_ns(self) -> int:
        return to_ns(self.dt)

    @property
    def n_steps(self) -> int:
        """Number of simulation steps of the run (t = 0 … duration - dt); a run until stopped
        (duration inf) has more than any run reaches."""
        if math.isinf(self.duration):
            return sys.maxsize
        return to_ns(self.duration) // self.dt_ns

    @property
    def mpc_every(self) -> int:
        """MPC step T in simulation steps."""
        return to_ns(self.mpc_step) // self.dt_ns

    @property
    def horizon_steps(self) -> int:
        """N = N_T / T, the number of MPC steps in the preview horizon."""
        return horizon_steps(self.preview_horizon, self.mpc_step)


@dataclass(frozen=True)
class RobotSpec:
    """The robot of a scenario (its ``robot:`` section but the start), as every node takes it;
    the description and the mesh paths as written, a relative file path made absolute from the
    scenario's folder."""

    description: str = ""
    mesh_paths: tuple[str, ...] = ()
    locked_joints: tuple[str, ...] = ()      # "joint=position" each
    task_frame: str = ""
    contact_frames: tuple[str, ...] = ()

    @property
    def locked(self) -> dict[str, float]:
        """{joint: locked position} (ConfigError for an entry that is not ``name=number``)."""
        return parse_locked_joints(self.locked_joints)


def parse_locked_joints(entries) -> dict[str, float]:
    """``["joint=0.04", ...]`` → {joint: 0.04}; ConfigError naming a malformed entry."""
    out = {}
    for e in entries:
        name, sep, value = str(e).partition("=")
        try:
            position = float(value)
        except ValueError:
            position = math.nan
        if not sep or not name.strip() or not math.isfinite(position):
            raise ConfigError(f"locked joint {e!r}: expected 'joint=position' with a finite "
                              "position [rad or m]")
        if name.strip() in out:
            raise ConfigError(f"locked joint {name.strip()!r} given twice")
        out[name.strip()] = position
    return out


@dataclass(frozen=True)
class ScenarioHeader(_Timing):
    """The values of a scenario that every node must agree on, readable without the robot model
    (``scenario_file.read_scenario_header``): the run length, the timing, the obstacles and the
    force bounds."""

    path: Path
    name: str
    duration: float
    dt: float
    mpc_step: float
    preview_horizon: float
    obstacle_ids: tuple[str, ...]
    obstacle_radii: tuple[float, ...]
    force_bound_ids: tuple[str, ...]
    robot: RobotSpec = RobotSpec()

    def value(self, key: str):
        """The scenario's value of ``key`` (a field name), as a node parameter takes it."""
        if key not in SCENARIO_KEYS:
            raise KeyError(f"{key!r} is not a scenario value (one of {SCENARIO_KEYS})")
        if key in ROBOT_KEYS:
            return getattr(self.robot, ROBOT_KEYS[key])
        return getattr(self, key)


#: The robot's values a node parameter can be bound to: {key: RobotSpec field}.
ROBOT_KEYS = {"robot_description": "description", "mesh_paths": "mesh_paths",
              "locked_joints": "locked_joints", "task_frame": "task_frame",
              "contact_frames": "contact_frames"}
#: The header fields a node parameter can be bound to (``parameter(..., scenario=KEY)``).
SCENARIO_KEYS = ("dt", "mpc_step", "preview_horizon", "obstacle_ids", "obstacle_radii",
                 "force_bound_ids", *ROBOT_KEYS)


@dataclass(frozen=True)
class Schedule:
    """Zero-order-hold schedule: ``values[j]`` holds on [times_ns[j], times_ns[j+1])."""

    times_ns: tuple[int, ...]
    values: np.ndarray  # (K, d)

    def index(self, t_ns: int) -> int:
        """Index of the entry in force at t_ns (the last whose time is <= t_ns); bisect on the
        sorted tuple (np.searchsorted would convert it to an array at every call)."""
        return max(bisect.bisect_right(self.times_ns, t_ns) - 1, 0)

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
class Scenario(_Timing):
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
    robot: RobotSpec = RobotSpec()

    @property
    def header(self) -> "ScenarioHeader":
        """What every node must agree on (timing, obstacles, force bounds, the robot)."""
        return ScenarioHeader(self.path, self.name, self.duration, self.dt, self.mpc_step,
                              self.preview_horizon, self.obstacle_ids, self.obstacle_radii,
                              self.force_bound_ids, self.robot)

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
        the node declares (``known``, e.g. the names of its config's parameters): a misspelt override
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


def standalone_scenario(robot: RobotSpec, q0, qd0=None, *, duration: float = 0.0, dt: float = DT,
                        mpc_step: float = MPC_STEP, preview_horizon: float = PREVIEW_HORIZON
                        ) -> Scenario:
    """The world of a node started without a scenario file: the robot alone, from q0 (no box,
    no obstacle, no force bound), for ``duration`` [s] (0: until stopped)."""
    q0 = frozen_array(q0)
    return Scenario(Path("(no scenario_file)"), "standalone", float(duration) or math.inf, dt,
                    mpc_step, preview_horizon, q0,
                    frozen_array(np.zeros_like(q0) if qd0 is None else qd0), robot=robot)
