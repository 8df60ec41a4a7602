"""Signed distance between the robot's collision primitives and sphere obstacles (coal).

Used for the metrics (the distance to the *real* obstacle, DESIGN.md) and for scenario validation
(an obstacle that starts inside the robot). The controller computes its own distances with
Jacobians in ``whole_body_controller.robot_state``; this is the plain geometric check.
Negative values are penetration depths (coal's signed distance for convex primitives).
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from .robot_model import RobotModel


class RobotObstacleDistance:
    """min over robot primitives of the signed distance to each sphere, at a configuration q."""

    def __init__(self, robot: RobotModel):
        self.robot = robot
        self.geom = robot.collision_model
        self.gdata = self.geom.createData()
        self.data = robot.model.createData()
        self._request = coal.DistanceRequest()
        self._shapes = [g.geometry for g in self.geom.geometryObjects]

    def distances(self, q, centres, radii) -> np.ndarray:
        """(n,) min signed distance robot – sphere i [m], with (n, 3) centres and (n,) radii."""
        pin.updateGeometryPlacements(self.robot.model, self.data, self.geom, self.gdata,
                                     np.asarray(q, dtype=float))
        out = np.full(len(radii), np.inf)
        poses = list(self.gdata.oMg)       # pin.SE3, which coal.distance takes as a transform
        for i, (c, r) in enumerate(zip(np.reshape(centres, (-1, 3)), radii)):
            sphere = coal.Sphere(float(r))
            tf = coal.Transform3s(np.eye(3), np.asarray(c, dtype=float))
            for shape, X in zip(self._shapes, poses):
                res = coal.DistanceResult()
                out[i] = min(out[i], coal.distance(shape, X, sphere, tf, self._request, res))
        return out

    def closest(self, q, centres, radii) -> float:
        """min over all spheres (inf without obstacles)."""
        d = self.distances(q, centres, radii)
        return float(d.min()) if d.size else float("inf")
