"""The robot model, loaded once from a URDF into Pinocchio (kinematics, dynamics, collision).

Every rigid-body quantity of the package comes from this Pinocchio model: the controller's M(q),
h(q, q̇), Jacobians and distances (paper eq. 1, 7-8), and the reference the MuJoCo simulation is
checked against. Errors are :class:`~smooth_constraint_control.contract.errors.ModelError` and name the file
or the frame, never a traceback from inside Pinocchio.

The model is robot-agnostic: any fixed-base URDF works (:mod:`.robot_description` says how a
robot is named: a path, ``package://``, ``example-robot-data:<name>``; its meshes are found there
too); joints that should not be controlled (e.g. gripper fingers) are locked at a given position
with ``locked_joints``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import coal
import numpy as np
import pinocchio as pin

from smooth_constraint_control.contract.errors import ConfigError, ModelError
from smooth_constraint_control.contract.scenario import RobotSpec

from .robot_description import prepared_urdf, resolve_description


def _check_urdf_file(path: Path) -> ET.Element:
    if not path.is_file():
        raise ModelError(f"{path}: URDF file not found")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"{path}: malformed URDF (XML error: {exc})") from None
    if root.tag != "robot":
        raise ModelError(f"{path}: malformed URDF (root element is <{root.tag}>, expected <robot>)")
    if root.find("link") is None:
        raise ModelError(f"{path}: malformed URDF (no <link> element)")
    return root


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class JointLimits:
    """Actuated-joint limits read from the URDF: position (rad), velocity (rad/s), effort (N m)."""

    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    tau_max: np.ndarray


@dataclass
class RobotModel:
    """A Pinocchio model of a fixed-base arm with its URDF path and actuated joint order.

    ``joint_names`` is the URDF's actuated-joint order: the order of q, q̇, τ in the whole package
    (``/joint_states``, ``/effort_controller/commands``). Only 1-DoF joints (revolute, prismatic)
    are supported; ``nq == nv`` holds.
    """

    urdf_path: Path
    model: pin.Model
    package_dirs: tuple[str, ...] = ()   # the mesh paths (robot_description.mesh_roots)
    locked_joints: Mapping[str, float] = field(default_factory=dict)
    full_model: pin.Model | None = field(default=None, repr=False)  # before locking joints
    urdf_xml: str = field(default="", repr=False)   # robot_description.prepared_urdf's text
    _collision_model: pin.GeometryModel | None = field(default=None, repr=False)

    @property
    def name(self) -> str:
        return self.model.name

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def joint_names(self) -> list[str]:
        return [self.model.names[i] for i in range(1, self.model.njoints)]

    @property
    def limits(self) -> JointLimits:
        m = self.model
        return JointLimits(
            q_min=_frozen(m.lowerPositionLimit),
            q_max=_frozen(m.upperPositionLimit),
            qd_max=_frozen(m.velocityLimit),
            tau_max=_frozen(m.effortLimit),
        )

    @property
    def total_mass(self) -> float:
        """Sum of the link masses in the URDF, fixed base link included [kg]."""
        # Pinocchio merges links on fixed joints into their parent's inertia, and the base link
        # into the universe's (index 0), so model.inertias holds every link's mass once.
        return float(sum(inertia.mass for inertia in self.model.inertias))

    def frame_id(self, frame: str) -> int:
        """Index of a frame by name; ModelError naming the frame and the known ones if absent."""
        if not self.model.existFrame(frame):
            known = sorted({f.name for f in self.model.frames if f.name != "universe"})
            raise ModelError(
                f"frame '{frame}' is not in robot '{self.name}' ({self.urdf_path}); "
                f"known frames: {', '.join(known)}"
            )
        return self.model.getFrameId(frame)

    def has_frame(self, frame: str) -> bool:
        return bool(self.model.existFrame(frame))

    @property
    def tip_frame(self) -> str:
        """The URDF's tip: the last frame carried by the last joint (a task frame's default:
        the LWR's probe tip, the Panda's ``panda_hand_tcp``, a UR's ``tool0``)."""
        last = self.model.njoints - 1
        names = [f.name for f in self.model.frames if f.parentJoint == last]
        return names[-1]

    def task_frame(self, frame: str = "") -> str:
        """``frame``, or the tip frame for ""."""
        return frame or self.tip_frame

    def frame_position(self, q, frame: str) -> np.ndarray:
        """World position of ``frame`` at configuration q (Pinocchio forward kinematics)."""
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, np.asarray(q, float))
        return data.oMf[self.frame_id(frame)].translation.copy()

    def sphere_distances(self, q, centre, radius: float) -> list[tuple[str, float]]:
        """(geometry name, signed distance [m]) of each collision primitive to a sphere at q,
        in the collision model's order (coal; negative = penetration)."""
        gmodel = self.collision_model
        gdata = gmodel.createData()
        pin.updateGeometryPlacements(self.model, self.model.createData(), gmodel, gdata,
                                     np.asarray(q, float))
        sphere = coal.Sphere(float(radius))
        tf = coal.Transform3s(np.eye(3), np.asarray(centre, float))
        out = []
        for g, oMg in zip(gmodel.geometryObjects, gdata.oMg):
            d = coal.distance(g.geometry, coal.Transform3s(oMg.rotation, oMg.translation), sphere,
                              tf, coal.DistanceRequest(), coal.DistanceResult())
            out.append((g.name, float(d)))
        return out

    def joint_index(self, joint: str) -> int:
        """Position of a joint in q (0-based) by name; ModelError if absent."""
        names = self.joint_names
        if joint not in names:
            raise ModelError(
                f"joint '{joint}' is not an actuated joint of '{self.name}' ({self.urdf_path}); "
                f"joints: {', '.join(names)}"
            )
        return names.index(joint)

    @property
    def collision_model(self) -> pin.GeometryModel:
        """The URDF's <collision> primitives as a Pinocchio GeometryModel (coal shapes)."""
        if self._collision_model is None:
            try:
                xml = self.urdf_xml or prepared_urdf(self.urdf_path, self.package_dirs).xml
                geom = pin.buildGeomFromUrdfString(self._unlocked, xml, pin.GeometryType.COLLISION)
            except Exception as exc:  # noqa: BLE001 - rewrap any Pinocchio/coal error with the file
                raise ModelError(f"{self.urdf_path}: cannot build collision geometry: {exc}") from None
            if self.locked_joints:
                geom = self._reduce_geometry(geom)
            self._collision_model = geom
        return self._collision_model

    @property
    def _unlocked(self) -> pin.Model:
        return self.full_model if self.full_model is not None else self.model

    def _reduce_geometry(self, geom: pin.GeometryModel) -> pin.GeometryModel:
        full = self._unlocked
        lock_ids = [full.getJointId(n) for n in self.locked_joints]
        q_ref = pin.neutral(full)
        for n, v in self.locked_joints.items():
            q_ref[full.joints[full.getJointId(n)].idx_q] = v
        _, reduced_geom = pin.buildReducedModel(full, geom, lock_ids, q_ref)
        return reduced_geom

    def random_configuration(self, rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
        """A uniformly random q inside the position limits shrunk by ``margin`` [rad]."""
        lim = self.limits
        return rng.uniform(lim.q_min + margin, lim.q_max - margin)


def load_robot_model(
    urdf_path: str | Path | None = None,
    *,
    locked_joints: Mapping[str, float] | None = None,
    package_dirs: Sequence[str] = (),
    required_frames: Sequence[str] = (),
    base_dir: str | Path | None = None,
) -> RobotModel:
    """Load a fixed-base robot (default: the package's KUKA LWR 4+).

    ``urdf_path``: a description as :func:`.robot_description.resolve_description` takes it (a
    path, a ``file://`` or ``package://`` URI, ``example-robot-data:<name>``; a relative path
    from ``base_dir``); ``package_dirs``: the mesh paths. ``locked_joints`` maps joint names to
    the position they are locked at (removed from q). ``required_frames`` are checked to exist,
    so a wrong frame name fails at load time. Raises ModelError naming the file (missing,
    malformed, a mesh not found, unsupported joints) or the frame.
    """
    path = resolve_description("" if urdf_path is None else str(urdf_path), base_dir, package_dirs)
    _check_urdf_file(path)
    xml = prepared_urdf(path, package_dirs).xml
    try:
        full = pin.buildModelFromXML(xml)
    except Exception as exc:  # noqa: BLE001 - any parser failure becomes one clear error
        raise ModelError(f"{path}: malformed URDF (Pinocchio: {exc})") from None
    locked = dict(locked_joints or {})
    model = full
    if locked:
        missing = [n for n in locked if not full.existJointName(n)]
        if missing:
            raise ModelError(f"{path}: joints to lock not in the URDF: {', '.join(missing)}")
        q_ref = pin.neutral(full)
        for n, v in locked.items():
            q_ref[full.joints[full.getJointId(n)].idx_q] = v
        model = pin.buildReducedModel(full, [full.getJointId(n) for n in locked], q_ref)
    if model.nq != model.nv or any(model.joints[i].nq != 1 for i in range(1, model.njoints)):
        raise ModelError(f"{path}: only 1-DoF joints (revolute, prismatic) are supported")
    if model.nv == 0:
        raise ModelError(f"{path}: the URDF has no movable joint")
    robot = RobotModel(urdf_path=path, model=model, package_dirs=tuple(package_dirs),
                       locked_joints=locked, full_model=full, urdf_xml=xml)
    for frame in required_frames:
        robot.frame_id(frame)
    return robot


def scenario_robot_model(spec: RobotSpec, where: str = "robot", *, section: str = "robot."
                         ) -> RobotModel:
    """The model of a scenario's (or a node's) robot (:class:`RobotSpec`): its description with
    its mesh paths and locked joints; its task and contact frames checked. ConfigError naming
    ``where`` (the scenario file, the node) and what was wrong: a URDF that does not load, a mesh
    or a joint to lock not found, a frame not in the robot (its key: ``section`` + the field,
    ``robot.task_frame`` in a scenario, ``task_frame`` for a node's parameter)."""
    try:
        robot = load_robot_model(spec.description or None, locked_joints=spec.locked,
                                 package_dirs=spec.mesh_paths)
    except ModelError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    frames = [("task_frame", spec.task_frame),
              *((f"contact_frames[{i}]", f) for i, f in enumerate(spec.contact_frames))]
    for key, frame in frames:
        if frame and not robot.has_frame(frame):
            known = sorted({f.name for f in robot.model.frames if f.name != "universe"})
            raise ConfigError(f"{where}: {section}{key}: frame {frame!r} is not in robot "
                              f"'{robot.name}' ({robot.urdf_path}); its frames: {', '.join(known)}")
    return robot


_LOADED: dict[RobotSpec, RobotModel] = {}


def shared_robot_model(spec: RobotSpec, where: str = "robot") -> RobotModel:
    """:func:`scenario_robot_model`, loaded once per process and description, for readers that
    only look at it (a run's checks, the metrics of its bag); a controller or a world gets its own."""
    if spec not in _LOADED:
        _LOADED[spec] = scenario_robot_model(spec, where)
    return _LOADED[spec]
