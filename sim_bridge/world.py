"""The simulated world of a scenario in MuJoCo (no ROS): the arm, the E1 box, mocap obstacles.

Built on :func:`smooth_constraint_control.models.mujoco_model.arm_spec` (the package URDF with pure torque
actuators clamped at the URDF effort limits, no self-collision), plus, in the same MjSpec (no second
model file):

- the scenario's fixed rigid box ``contact_box`` (contype 0, conaffinity ROBOT_CONTYPE: only the arm
  touches it), whose contact parameters win over the arm's through ``priority = 1``;
- one mocap sphere per obstacle (``obstacle_<id>``, contype = conaffinity = 0: no physical contact;
  the metrics measure penetration), moved to the schedule's position at every step;
- solver settings chosen for a steady 20 N push (measured in test/test_sim_world.py and
  docs/sim_bridge.md): ``implicitfast`` integrator, dt from the scenario (1 ms), Newton solver
  (100 iterations, tolerance 1e-10), elliptic friction cone, condim 3 with friction 1.0, a stiff
  contact ``solref = (0.004, 1.0)`` (time constant 4 dt, critically damped; MuJoCo needs ≥ 2 dt)
  and ``solimp = (0.99, 0.999, 0.001)``; no noslip (the static tangential force of the E1 hold
  stays inside the cone, see docs).
- joint damping and Coulomb friction (frictionloss) per joint, default 0 (the URDF's values).

Equation of motion integrated by MuJoCo (paper eq. 1 with the contact force as external force):
M(q) q̈ + h(q, q̇) = τ + J_c(q)^T F_c − D q̇ (D = joint damping).

Contact wrench (:meth:`SimWorld.contact_wrench`): measured by two MuJoCo contact sensors in the
same MjSpec (``mjSENS_CONTACT``, computed by ``mj_step`` itself from ``mj_contactForce``):
``tool_box_contact`` matches the contacts between the box and the body carrying the site of the
tool frame (:func:`tool_frame`: the scenario's first contact frame, else its task frame, else the
URDF's tip; on the LWR its probe's tip, on ``link_7``), reduced to their net wrench
(``reduce = netforce``: the force on the second match, the tool, in the WORLD frame, and its
torque about the force-weighted centroid), ``box_contacts`` counts every contact of the box. The
step turns the torque to the tool point, τ_tip = τ_c + (p_c − p_tip) × f, in world axes. It is
the force that acted during the last step (the sensors are evaluated at the state the last ``mj_step`` started from, with its contacts
and constraint forces), like a sensor sampled at the step: published with the state at t_k it is
the force over [t_{k-1}, t_k]; zero at t = 0. Contacts of other links with the box are counted
apart (``other_contacts``) and not included.

Safe hold (:meth:`SimWorld.hold_torque`): τ = g(q) − D_h M(q) q̇, gravity g(q) from the Pinocchio
model (paper eq. 1 at rest) plus joint damping at the rate D_h = ``hold_damping`` [1/s], scaled
by M(q) so that it is stable on the light wrist joints at dt = 1 ms.

Commands (:meth:`SimWorld.step`): τ of the URDF's joint order; a command of the wrong length or with
NaN/inf is rejected (counted) and the safe hold is applied for that step; ``None`` = safe hold.
A diverging simulation (MuJoCo's bad qpos/qvel/qacc warnings, after which MuJoCo would reset the
state silently) raises :class:`SimulationError` instead of continuing from a reset state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from smooth_constraint_control.models.mujoco_model import (ROBOT_CONTYPE, actuator_name, arm_spec,
                                                    qpos_indices, site_name)
from smooth_constraint_control.models.robot_model import RobotModel, scenario_robot_model
from smooth_constraint_control.contract.scenario import Scenario
from smooth_constraint_control.contract.scenario_player import ScenarioPlayer
from smooth_constraint_control.qp_support import fixed_order as fo

BOX_NAME = "contact_box"
TOOL_CONTACT_SENSOR = "tool_box_contact"   # net wrench box -> tool body (found, force, torque, pos)
BOX_CONTACT_SENSOR = "box_contacts"        # every contact of the box (found)

# Contact and solver settings (module docstring explains the choice).
CONTACT_SOLREF = (0.004, 1.0)
CONTACT_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
CONTACT_FRICTION = (1.0, 0.005, 0.0001)
CONTACT_CONDIM = 3
SOLVER_ITERATIONS = 100
SOLVER_TOLERANCE = 1e-10


def _index(idx: np.ndarray):
    """A slice for indices that form one ascending contiguous range (basic indexing, no gather:
    the arm's joints are MuJoCo's first ones), else the index array itself."""
    idx = np.asarray(idx, dtype=int)
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


def obstacle_body_name(obstacle_id: str) -> str:
    return f"obstacle_{obstacle_id}"


class SimulationError(RuntimeError):
    """MuJoCo flagged a diverging state (it would silently reset the state to its defaults)."""


_DIVERGENCE = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
               mujoco.mjtWarning.mjWARN_BADQACC)


@dataclass(frozen=True)
class WorldSettings:
    """Joint damping D [N m s/rad] and friction [N m] of every joint (0 = the URDF's values);
    mass-scaled damping rate D_h of the safe hold [1/s] (τ = g(q) − D_h M(q) q̇)."""

    joint_damping: float = 0.0
    joint_friction: float = 0.0
    hold_damping: float = 20.0

    def __post_init__(self):
        for name in ("joint_damping", "joint_friction", "hold_damping"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {v}")


@dataclass(frozen=True)
class ContactWrench:
    """Contact wrench on the robot, world frame: force [N], torque about the tool point [N m]."""

    force: np.ndarray
    torque: np.ndarray
    contacts: int        # contacts between the tool body and the box
    other_contacts: int  # contacts of other robot links with the box (not in the wrench)


def _read_only_zeros(n: int) -> np.ndarray:
    a = np.zeros(n)
    a.flags.writeable = False
    return a


#: no contact (at t = 0, without a box, or off the box): one shared value, its arrays read-only
NO_CONTACT = ContactWrench(_read_only_zeros(3), _read_only_zeros(3), 0, 0)


def tool_frame(scenario: Scenario, robot: RobotModel) -> str:
    """The frame whose body's contacts with the box are measured and about which their wrench
    is given: the scenario's first contact frame, else its task frame (the URDF's tip for "")."""
    spec = scenario.robot
    return spec.contact_frames[0] if spec.contact_frames else robot.task_frame(spec.task_frame)


def world_spec(robot: RobotModel, scenario: Scenario, settings: WorldSettings) -> mujoco.MjSpec:
    """The MjSpec of the arm plus the scenario's box and obstacles, with the solver settings."""
    tool = tool_frame(scenario, robot)
    spec = arm_spec(robot, timestep=scenario.dt, frames=[tool])
    opt = spec.option
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.iterations = SOLVER_ITERATIONS
    opt.tolerance = SOLVER_TOLERANCE
    joints = {j.name: j for j in spec.joints}
    for name in robot.joint_names:
        joints[name].damping = np.array([settings.joint_damping, 0.0, 0.0])
        joints[name].frictionloss = settings.joint_friction
    if scenario.box is not None:
        b = scenario.box
        g = spec.worldbody.add_geom()
        g.name = BOX_NAME
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = np.asarray(b.half_size, dtype=float)
        g.pos = np.asarray(b.center, dtype=float)
        g.quat = np.asarray(b.quat, dtype=float)
        g.contype = 0
        g.conaffinity = ROBOT_CONTYPE
        g.condim = CONTACT_CONDIM
        g.priority = 1
        g.friction = np.array(CONTACT_FRICTION)
        g.solref = np.array(CONTACT_SOLREF)
        g.solimp = np.array(CONTACT_SOLIMP)
        g.rgba = np.array([0.6, 0.6, 0.6, 1.0])
        _add_box_sensors(spec, tool)
    for obs in scenario.obstacles:
        body = spec.worldbody.add_body()
        body.name = obstacle_body_name(obs.id)
        body.mocap = True
        body.pos = np.asarray(obs.schedule.values[0], dtype=float)
        g = body.add_geom()
        g.name = f"{body.name}_geom"
        g.type = mujoco.mjtGeom.mjGEOM_SPHERE
        g.size = np.array([obs.radius, 0.0, 0.0])
        g.contype = 0
        g.conaffinity = 0
        g.rgba = np.array([0.9, 0.2, 0.2, 0.5])
    return spec


_NET_WRENCH = (mujoco.mjtConDataField.mjCONDATA_FOUND, mujoco.mjtConDataField.mjCONDATA_FORCE,
               mujoco.mjtConDataField.mjCONDATA_TORQUE, mujoco.mjtConDataField.mjCONDATA_POS)
_REDUCE_NETFORCE = 3     # the contact sensor's reduce="netforce" (intprm[1]; MJCF XML reference)


def _add_box_sensors(spec: mujoco.MjSpec, tool: str) -> None:
    """The two contact sensors of the module docstring (MJCF ``<contact geom1=box body2=tool
    data="found force torque pos" reduce="netforce"/>`` and ``<contact geom1=box/>``): the tool's
    body is the body of the tool frame's site."""
    tool_body = spec.site(site_name(tool)).parent.name
    for name, body, fields in ((TOOL_CONTACT_SENSOR, tool_body, _NET_WRENCH),
                               (BOX_CONTACT_SENSOR, None, _NET_WRENCH[:1])):
        s = spec.add_sensor()
        s.name, s.type = name, mujoco.mjtSensor.mjSENS_CONTACT
        s.objtype, s.objname = mujoco.mjtObj.mjOBJ_GEOM, BOX_NAME
        if body is not None:
            s.reftype, s.refname = mujoco.mjtObj.mjOBJ_BODY, body
        s.intprm[0] = sum(1 << int(f) for f in fields)
        s.intprm[1] = _REDUCE_NETFORCE
        s.intprm[2] = 1


class SimWorld:
    """One scenario's MuJoCo world, stepped with joint torques at dt; step k is at t = k·dt."""

    def __init__(self, scenario: Scenario, robot: RobotModel | None = None,
                 settings: WorldSettings | None = None):
        self.scenario = scenario
        self.robot = robot if robot is not None else scenario_robot_model(scenario.robot)
        self.tool_frame = tool_frame(scenario, self.robot)
        self.settings = settings or WorldSettings()
        self.player = ScenarioPlayer(scenario)
        self.model = world_spec(self.robot, scenario, self.settings).compile()
        self.data = mujoco.MjData(self.model)
        self.n = self.robot.nv
        self._qa, self._va = qpos_indices(self.model, self.robot.joint_names)
        self._act = np.array([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR,
                                                actuator_name(j)) for j in self.robot.joint_names])
        self._site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE,
                                       site_name(self.tool_frame))
        self._sensors = self._box_sensor_views()
        self._mocap = np.array([self.model.body_mocapid[mujoco.mj_name2id(
            self.model, mujoco.mjtObj.mjOBJ_BODY, obstacle_body_name(o.id))]
            for o in scenario.obstacles], dtype=int)
        self._pdata = self.robot.model.createData()
        # views of MjData's own arrays (allocated once by MuJoCo, reset in place) and the
        # arm's indices as slices: the per-step reads and writes without lookups or gathers
        d = self.data
        self._qpos, self._qvel, self._ctrl, self._force = d.qpos, d.qvel, d.ctrl, d.actuator_force
        self._qa_i, self._va_i, self._act_i = _index(self._qa), _index(self._va), _index(self._act)
        self._warnings = d.warning.number
        self._divergence = np.array([int(w) for w in _DIVERGENCE])
        self._site_pos = d.site_xpos[self._site]       # the tool tip site's row (a view)
        self.reset()

    # -- state -------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to t = 0: q0, q̇0 of the scenario, counters cleared."""
        mujoco.mj_resetData(self.model, self.data)
        self.k = 0
        self.data.qpos[self._qa] = self.scenario.q0
        self.data.qvel[self._va] = self.scenario.qd0
        self._applied = np.zeros(self.n)
        self._wrench = NO_CONTACT
        self.rejected = 0     # commands rejected (wrong length, NaN/inf)
        self.hold_steps = 0   # steps run on the safe hold
        self._place_obstacles()
        mujoco.mj_forward(self.model, self.data)

    @property
    def t(self) -> float:
        """Sim time of the current step [s]."""
        return self.player.time(self.k)

    @property
    def done(self) -> bool:
        return self.k >= self.scenario.n_steps

    @property
    def q(self) -> np.ndarray:
        return self._qpos[self._qa_i].copy()

    @property
    def qd(self) -> np.ndarray:
        return self._qvel[self._va_i].copy()

    def state_views(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q̇, applied τ) without copies: views of MjData's arrays (of the joints' slice) and
        the world's own applied τ, for a reader that copies them before the next step (the node's
        per-step messages and checks); never written through."""
        return self._qpos[self._qa_i], self._qvel[self._va_i], self._applied

    @property
    def applied_effort(self) -> np.ndarray:
        """Torque applied during the last step (after clamping at the limits) [N m]; 0 at t = 0."""
        return self._applied.copy()

    def obstacle_positions(self) -> np.ndarray:
        """(n, 3) obstacle centres now (the schedule at t_k)."""
        return self.data.mocap_pos[self._mocap].copy().reshape(-1, 3)

    def contact_wrench(self) -> ContactWrench:
        """The contact wrench measured over the last step (zero at t = 0); see the module docstring."""
        return self._wrench

    def _box_sensor_views(self):
        """(found, force, torque, centroid, box contacts): views of the contact sensors' data in
        MjData's sensordata (written by every ``mj_step``), or None without a box."""
        m, sd = self.model, self.data.sensordata
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, n)
               for n in (TOOL_CONTACT_SENSOR, BOX_CONTACT_SENSOR)]
        if min(ids) < 0:
            return None
        a, b = (int(m.sensor_adr[i]) for i in ids)
        return sd[a:a + 1], sd[a + 1:a + 4], sd[a + 4:a + 7], sd[a + 7:a + 10], sd[b:b + 1]

    def _measure_wrench(self) -> ContactWrench:
        """Box → tool-body contact wrench on the robot (world frame; torque about the tool point) from
        the contact sensors, evaluated by the last ``mj_step`` at the state it started from (the
        site position read here is of the same state: ``mj_step`` integrates after it)."""
        if self._sensors is None:
            return NO_CONTACT
        found, force, torque, centroid, box = self._sensors
        n_box = int(box[0])
        if n_box == 0:
            return NO_CONTACT
        n_tool = int(found[0])
        fx, fy, fz = f = force.tolist()
        cx, cy, cz = centroid.tolist()
        sx, sy, sz = self._site_pos.tolist()
        rx, ry, rz = cx - sx, cy - sy, cz - sz
        tx, ty, tz = torque.tolist()      # τ_c + r × f, in floats (a NumPy call per term costs more)
        tau = np.array([tx + (ry * fz - rz * fy), ty + (rz * fx - rx * fz), tz + (rx * fy - ry * fx)])
        return ContactWrench(np.array(f), tau, n_tool, n_box - n_tool)

    # -- torques -----------------------------------------------------------------------------------
    def gravity(self, q: np.ndarray | None = None) -> np.ndarray:
        """g(q) from the Pinocchio model (paper eq. 1, q̈ = q̇ = 0)."""
        q = self.q if q is None else q
        return pin.computeGeneralizedGravity(self.robot.model, self._pdata, q).copy()

    def hold_torque(self) -> np.ndarray:
        """Safe hold τ = g(q) − D_h M(q) q̇: Pinocchio gravity plus mass-scaled joint damping.

        Scaling by M(q) (Pinocchio CRBA) makes the damping rate D_h [1/s] the same on every joint
        (q̈ ≈ −D_h q̇): a plain gain would be explicit-unstable on the wrist, whose inertia
        (≈ 7e-5 kg m² for joint_7) gives D dt / I ≫ 2 for any useful D.
        """
        q, qd = self.q, self.qd
        M = pin.crba(self.robot.model, self._pdata, q)
        M = np.triu(M) + np.triu(M, 1).T
        return self.gravity(q) - self.settings.hold_damping * fo.matmul(M, qd)

    def valid_command(self, tau) -> np.ndarray | None:
        """τ as a float array if it has n finite values, else None."""
        try:
            a = np.asarray(tau, dtype=float)
        except (TypeError, ValueError):
            return None
        if a.shape != (self.n,):
            return None
        # fast path: a finite sum of squares means every entry is finite (else each is checked)
        if not math.isfinite(a.dot(a)) and not np.all(np.isfinite(a)):
            return None
        return a

    def step(self, tau=None) -> bool:
        """Apply τ (None → safe hold) for one step dt and advance t; returns True if τ was used.

        A wrong-length or non-finite τ is rejected (``rejected`` += 1) and the safe hold is applied.
        """
        cmd = None
        if tau is not None:
            cmd = self.valid_command(tau)
            if cmd is None:
                self.rejected += 1
        used = cmd is not None
        if not used:
            cmd = self.hold_torque()
            self.hold_steps += 1
        self._ctrl[self._act_i] = cmd
        mujoco.mj_step(self.model, self.data)
        if np.count_nonzero(self._warnings[self._divergence]):
            raise SimulationError(f"MuJoCo diverged at t = {self.t:.3f} s (bad qpos/qvel/qacc); "
                                  "the run is invalid")
        self._applied = self._force[self._act_i].copy()
        self._wrench = self._measure_wrench()
        self.k += 1
        self._place_obstacles()
        return used

    def _place_obstacles(self) -> None:
        if len(self._mocap):
            self.data.mocap_pos[self._mocap] = self.player.obstacle_positions(self.k)

    def state_snapshot(self) -> np.ndarray:
        """[t, q, q̇, applied τ] as one array (for determinism checks and logs)."""
        return np.concatenate([[self.t], self.q, self.qd, self._applied])
