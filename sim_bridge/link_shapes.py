"""The robot's links as shapes a viewer draws (no ROS): one shape per collision geometry of the
URDF (Pinocchio's GeometryModel, the one the controller's distance constraints use) and its
world pose at a configuration (Pinocchio's geometry placements, ``oMg``).

A sphere, a cylinder (axis z), a box and a mesh (its file and scale) are one shape each; a
capsule is its cylinder and the two end spheres. Other coal shapes (cone, convex hull without a
file, plane) have no drawn form and are left out, named in :attr:`LinkShapes.left_out`.
What the sim publishes as ``/robot_markers`` (sim_bridge/messages.py, ``robot_markers_msg``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from smooth_constraint_control.models.robot_model import RobotModel

SPHERE, CYLINDER, BOX, MESH = "sphere", "cylinder", "box", "mesh"
#: the robot's colour in viewers (/robot_markers) and in the videos (study/video.py)
ROBOT_RGBA = (0.93, 0.55, 0.16, 1.0)


@dataclass(frozen=True)
class LinkShape:
    """One drawn shape: ``kind``, its full extents ``scale`` (x, y, z) [m] (a sphere's and a
    cylinder's diameter, a cylinder's length, a box's sides; a mesh's scale factors), its pose
    in the geometry's frame (None: the geometry's own), and a mesh's file URI."""

    name: str
    geometry: int            # index in the collision model
    kind: str
    scale: tuple[float, float, float]
    offset: pin.SE3 | None = None
    mesh: str = ""


def _shapes_of(index: int, g: pin.GeometryObject) -> list[LinkShape]:
    shape, name, eye = g.geometry, g.name, None
    if isinstance(shape, coal.Sphere):
        d = 2.0 * shape.radius
        return [LinkShape(name, index, SPHERE, (d, d, d), eye)]
    if isinstance(shape, coal.Cylinder):
        d = 2.0 * shape.radius
        return [LinkShape(name, index, CYLINDER, (d, d, 2.0 * shape.halfLength), eye)]
    if isinstance(shape, coal.Box):
        return [LinkShape(name, index, BOX, tuple(float(x) for x in 2.0 * shape.halfSide), eye)]
    if isinstance(shape, coal.Capsule):
        d, h = 2.0 * shape.radius, shape.halfLength
        ends = [LinkShape(f"{name}/end{i}", index, SPHERE, (d, d, d),
                          pin.SE3(np.eye(3), np.array([0.0, 0.0, s * h])))
                for i, s in enumerate((-1.0, 1.0))]
        return [LinkShape(name, index, CYLINDER, (d, d, 2.0 * h), eye), *ends]
    if g.meshPath and Path(g.meshPath).is_file():
        return [LinkShape(name, index, MESH, tuple(float(x) for x in g.meshScale), eye,
                          Path(g.meshPath).resolve().as_uri())]
    return []


class LinkShapes:
    """The shapes of a robot's collision geometry and their world poses at q."""

    def __init__(self, robot: RobotModel):
        self._model = robot.model
        self._data = robot.model.createData()
        self._geom = robot.collision_model
        self._gdata = self._geom.createData()
        self.shapes: list[LinkShape] = []
        self.left_out: list[str] = []
        for i, g in enumerate(self._geom.geometryObjects):
            got = _shapes_of(i, g)
            self.shapes.extend(got)
            if not got:
                self.left_out.append(f"{g.name} ({type(g.geometry).__name__})")

    def __len__(self) -> int:
        return len(self.shapes)

    def poses(self, q) -> np.ndarray:
        """(n, 7): each shape's world position and orientation quaternion (x, y, z, w) at q."""
        pin.forwardKinematics(self._model, self._data, np.asarray(q, dtype=float))
        pin.updateGeometryPlacements(self._model, self._data, self._geom, self._gdata)
        out = np.empty((len(self.shapes), 7))
        placements = self._gdata.oMg
        for row, s in zip(out, self.shapes):
            pose = placements[s.geometry] if s.offset is None else placements[s.geometry] * s.offset
            row[:3] = pose.translation
            row[3:] = pin.Quaternion(pose.rotation).coeffs()      # (x, y, z, w)
        return out
