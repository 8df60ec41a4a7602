"""One per-tick robot state: every rigid-body quantity the QP needs, computed once by Pinocchio.

Like pink's ``Configuration``: the tasks and constraints read from this object and never call
Pinocchio themselves. :meth:`RobotState.update` runs, for (q, q̇):

- ``forwardKinematics(q, q̇, 0)``: joint placements, velocities and the *bias* accelerations
  (the accelerations with q̈ = 0, i.e. J̇q̇);
- ``crba`` -> M(q) (symmetrised), ``nonLinearEffects`` -> h(q, q̇) = n(q, q̇) of eq. 1;
- ``computeJointJacobians`` + frame Jacobians J(q) (LOCAL_WORLD_ALIGNED) and the classical frame
  accelerations J̇(q, q̇)q̇ for the task and contact frames (§II.A);
- the distances between every movable robot collision primitive (Pinocchio GeometryModel, coal
  shapes, from ``RobotModel.collision_model``) and each obstacle centre (a radius-0 coal sphere),
  with the witness points, for the obstacle avoidance constraint (eq. 7-8).

Distance Jacobian (eq. 8). For the pair (robot primitive on joint j, obstacle centre c) with the
robot witness point p and the unit normal n = (p - c)/‖p - c‖ (pointing from the obstacle to the
robot), the point Jacobian in the world frame is J_p = J_v - [p]x J_ω, where (J_v; J_ω) is
Pinocchio's WORLD joint Jacobian of j (``data.J`` restricted to the support of j). Hence

    ∂d/∂q = n^T J_p = [n; -(n x p)]^T J_world            (one row per pair)

and the bias term n^T J̇_p q̇ = n^T a_p with the classical acceleration of the witness point for
q̈ = 0, from Pinocchio's WORLD Jacobian and its time variation (``computeJointJacobiansTimeVariation``,
restricted to the primitive's chain S): (v, ω) = J S q̇, (a, α) = J̇ S q̇ at the world origin,
a_p = a + α x p + ω x (v + ω x p). The witness point is treated as fixed on the body over one
tick and n as evolving continuously (the paper's assumption below eq. 7).

Activation: rows whose distance d = dist - r̄ exceeds ``activation_distance`` are inactive; they are
provably slack as long as the approach speed stays below (activation_distance - d_safe)/δt_c
(3.8 m/s for the defaults). Broad phase: a pair whose lower bound from the primitive's bounding
sphere, ‖centre_p - c‖ - R_p, exceeds ``activation_distance`` + r̄ is inactive without its narrow
phase: its distance is that bound, its witness the primitive's centre; an obstacle with every
pair beyond it costs no eq. 8 kernel either (its rows stay inactive). For robots made of
primitives (the LWR) the native update applies it in C++ (coal's computeDistance for the pairs
kept); the Python path computes every pair in one ``computeDistances`` call and overwrites the
skipped ones the same way (the same numbers). Robots with meshes (the Panda) compute a pair only
when its bound is within reach, the others get an infinite distance. So the reported minimum
distance of an obstacle is exact below the activation distance and a lower bound beyond it.
"""

from __future__ import annotations

from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from smooth_constraint_control.models.robot_model import RobotModel
from smooth_constraint_control.qp_support import fixed_order as fo

from . import native_update
from .obstacle_batch import WIDTH, CentreOnly, ObstacleBatch
from .obstacle_pairs import (PAIR_BUFFERS, ObstacleDistances, bound_lower, mesh_pairs,
                             pair_quantities)

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_PRIMITIVES = (coal.Sphere, coal.Cylinder, coal.Capsule, coal.Box, coal.Ellipsoid, coal.Cone)


@dataclass
class FrameState:
    """Task/contact frame at this tick (world-aligned): pose, 6-D Jacobian, velocity, J̇q̇."""

    position: np.ndarray      # (3,) [m]
    rotation: np.ndarray      # (3, 3)
    jacobian: np.ndarray      # (6, nv) [linear; angular], LOCAL_WORLD_ALIGNED
    velocity: np.ndarray      # (6,) [m/s; rad/s]
    bias_acceleration: np.ndarray  # (6,) classical J̇q̇ [m/s²; rad/s²]


class RobotState:
    """Pinocchio model + data + geometry of one robot, refreshed once per control tick."""

    def __init__(self, robot: RobotModel, frames: list[str], obstacle_ids: list[str] = (),
                 activation_distance: float = 0.2, kernels=None, native: bool = False):
        """``kernels``: the compiled eq. 8 kernels (None: NumPy); ``native``: the model update in
        one C call (:mod:`.native_update`) where built and covering this state, bit for bit."""
        self.activation_distance = float(activation_distance)
        self.robot = robot
        self.model = robot.model
        self.data = d = self.model.createData()
        self.nv = nv = self.model.nv
        self.frame_names = list(dict.fromkeys(frames))
        self._frame_ids = {name: robot.frame_id(name) for name in self.frame_names}
        self._fids = list(self._frame_ids.values())
        # per-frame quantities stacked (frame i of frame_names), rewritten in place each tick;
        # self.frames[name] holds views of row i
        F = len(self.frame_names)
        self.frame_position, self.frame_rotation = np.zeros((F, 3)), np.zeros((F, 3, 3))
        self.frame_jacobian, self.frame_velocity = np.zeros((F, 6, nv)), np.zeros((F, 6))
        self.frame_bias = np.zeros((F, 6))
        self.frames: dict[str, FrameState] = {
            name: FrameState(self.frame_position[i], self.frame_rotation[i], self.frame_jacobian[i],
                             self.frame_velocity[i], self.frame_bias[i])
            for i, name in enumerate(self.frame_names)}
        self.q = pin.neutral(self.model)
        self.qd = np.zeros(nv)
        #: this tick's (q, q̇) in fixed buffers (for the C and compiled code that binds them once)
        self.q_now, self.qd_now = self.q.copy(), self.qd.copy()
        # views of Pinocchio's own buffers (computeAllTerms writes them in place, never resizes)
        self.M, self.h, self.J_world, self.dJ_world = d.M, d.nle, d.J, d.dJ
        self.obstacle_ids = list(obstacle_ids)
        self.obstacles: dict[str, ObstacleDistances] = {}
        self._setup_geometry()
        #: the compiled eq. 8 kernel (whole_body_controller.compiled), None = NumPy (the reference)
        self.kernels = kernels if self.obstacle_ids and self._primitives_only else None
        #: the model update in C (None: the Python calls below, the reference)
        self.native = None
        if native and (not self.obstacle_ids or self.kernels is not None):
            self.native = native_update.create(self)

    # -- set-up ------------------------------------------------------------------------------------
    def _setup_geometry(self) -> None:
        self.pair_names: list[str] = []
        self._primitives_only = False
        if not self.obstacle_ids:
            self.geom_model = None
            self._setup_pair_buffers()
            return
        gm = self.robot.collision_model.copy()
        robot_geoms = [i for i, g in enumerate(gm.geometryObjects) if g.parentJoint > 0]
        self.pair_names = [gm.geometryObjects[i].name for i in robot_geoms]
        self._pair_geoms = np.array(robot_geoms, dtype=np.int64)
        self._pair_joint = np.array([gm.geometryObjects[i].parentJoint for i in robot_geoms])
        # support mask: column c of the WORLD Jacobian moves primitive k iff joint of c supports it
        supp = np.zeros((len(robot_geoms), self.nv), dtype=bool)
        for k, j in enumerate(self._pair_joint):
            for a in self.model.supports[int(j)]:
                if a > 0:
                    supp[k, self.model.joints[a].idx_v] = True
        self._support = supp
        # broadphase: each primitive's centre offset in its joint frame and a bounding radius
        off, rad = [], []
        for i in robot_geoms:
            g = gm.geometryObjects[i]
            shape = g.geometry
            if isinstance(shape, coal.Capsule):     # its caps reach r + h/2 from the centre
                off.append(np.array(g.placement.translation))
                rad.append(float(shape.radius + shape.halfLength))
            elif isinstance(shape, (coal.Sphere, coal.Cylinder)):  # noqa: SIM114
                off.append(np.array(g.placement.translation))
                rad.append(float(np.hypot(shape.radius, getattr(shape, "halfLength", 0.0))))
            elif isinstance(shape, coal.Box):
                off.append(np.array(g.placement.translation))
                rad.append(fo.norm(shape.halfSide))
            else:  # meshes and other shapes: their local AABB's bounding sphere
                shape.computeLocalAABB()
                off.append(np.array(g.placement.act(np.asarray(shape.aabb_center))))
                rad.append(float(shape.aabb_radius))
        self._geom_offset = np.array(off)
        self._bound_radius = np.array(rad)
        self._primitives_only = all(isinstance(gm.geometryObjects[i].geometry, _PRIMITIVES)
                                    for i in robot_geoms)
        self._obstacle_geom = {}
        self._pairs = {}
        for oid in self.obstacle_ids:
            obj = pin.GeometryObject(f"obstacle::{oid}", 0, 0, pin.SE3.Identity(), coal.Sphere(0.0))
            obj.parentFrame = 0
            gidx = gm.addGeometryObject(obj)
            self._obstacle_geom[oid] = gidx
            first = gm.collisionPairs.__len__()
            for i in robot_geoms:
                gm.addCollisionPair(pin.CollisionPair(i, gidx))
            self._pairs[oid] = range(first, first + len(robot_geoms))
        self.geom_model = gm
        self.geom_data = pin.GeometryData(gm)
        # references into geom_data.distanceResults (updated in place by computeDistances; indexing
        # the bound std::vector costs µs per access, so the per-obstacle lists are taken once)
        results = list(self.geom_data.distanceResults)
        self._results = {oid: results[r.start:r.stop] for oid, r in self._pairs.items()}
        self._nearest1 = {oid: [r.getNearestPoint1 for r in res] for oid, res in self._results.items()}
        # the compiled path's reads: the unbound accessors mapped over the results (the fewest
        # Python steps per pair), the witness points concatenated into a flat view of their rows
        self._min_distance_of = self._nearest_point_of = None
        if results:
            result_type = type(results[0])
            self._min_distance_of = result_type.min_distance.fget
            self._nearest_point_of = result_type.getNearestPoint1
        self._support_f = supp.astype(float)
        # the obstacle's own placement in geom_data.oMg (a reference: set in place each tick)
        self._obstacle_oMg = {oid: self.geom_data.oMg[g] for oid, g in self._obstacle_geom.items()}
        self._setup_pair_buffers()

    def _setup_pair_buffers(self) -> None:
        """Stacked eq. 8 buffers (:data:`PAIR_BUFFERS`), obstacle k of obstacle_ids in row k (the
        compiled path writes them in place; its ObstacleDistances hold views of row k)."""
        K, P = len(self.obstacle_ids), len(self.pair_names)
        for name, (tail, dtype) in PAIR_BUFFERS.items():
            setattr(self, name, np.zeros((K, P, *(self.nv if d == "nv" else d for d in tail)), dtype))
        # per obstacle: its row of every buffer (views taken once), in PAIR_BUFFERS' order for
        # the kernel, by field for its ObstacleDistances
        self._pair_rows = {oid: tuple(getattr(self, name)[k] for name in PAIR_BUFFERS)
                           for k, oid in enumerate(self.obstacle_ids)}
        self._pair_views = {oid: ObstacleDistances(**{name[5:]: row for name, row in
                                                      zip(PAIR_BUFFERS, self._pair_rows[oid])})
                            for oid in self.obstacle_ids}
        # the compiled kernel's outputs besides the pair buffers (per obstacle: computed; the
        # primitives' motion, once per tick) and the obstacles' rows
        self._obstacle_row = {oid: k for k, oid in enumerate(self.obstacle_ids)}
        self._batch_ok = np.zeros(K, bool)
        self._far = np.zeros(K, np.uint8)     # the Python path's broad-phase flags (native: its own)
        #: the obstacles of the tick (ObstacleBatch's table: one row per obstacle id) and which
        #: rows it gave; the native update and the compiled kernels read them in place
        self.obstacle_table = np.zeros((K, WIDTH))
        self.obstacle_present = np.zeros(K, np.uint8)
        self._all_rows = np.arange(K, dtype=np.int64)
        self._motion = np.zeros((P, 12))
        self._witness_flat = {oid: self.pair_witness[k].reshape(-1)
                              for k, oid in enumerate(self.obstacle_ids)}

    def clear_pairs(self) -> None:
        """Every pair buffer zero and no obstacle held (as before any update)."""
        for name in PAIR_BUFFERS:
            getattr(self, name).fill(0)
        self.obstacles = {}

    # -- per tick ----------------------------------------------------------------------------------
    def gather(self, obstacles: dict) -> ObstacleBatch | None:
        """This tick's obstacles {id: ObstacleState} into the state's obstacle table (None: a
        value not a number, or a centre not 3 of them)."""
        return ObstacleBatch.gather(obstacles, self.obstacle_ids, self._obstacle_row,
                                    self.obstacle_table, self.obstacle_present, self._all_rows)

    def update(self, q: np.ndarray, qd: np.ndarray,
               obstacle_centres: dict[str, np.ndarray] | None = None,
               obstacle_radii: dict[str, float] | None = None, *,
               batch: ObstacleBatch | None = None) -> None:
        """Recompute everything for (q, q̇) and the obstacle centres {id: (3,)} of this tick
        (or ``batch``, the same gathered: the controller's tick; then the centres and radii
        arguments are not read).

        ``obstacle_radii`` only widens the broadphase: pairs whose bounding-sphere lower bound on
        the distance exceeds ``activation_distance`` + radius are not computed (rows inactive).

        One Pinocchio pass: ``computeAllTerms`` = forwardKinematics(q, q̇, 0) (placements,
        velocities, bias accelerations J̇q̇), crba (M, both triangles), nonLinearEffects (h),
        computeJointJacobians and their time variation (data.J, data.dJ); then per frame its
        placement, Jacobian, velocity and classical acceleration.
        """
        m, d = self.model, self.data
        self.q = q = np.array(q, dtype=float)
        self.qd = qd = np.array(qd, dtype=float)
        if q.shape != self.q_now.shape or qd.shape != self.qd_now.shape:   # (no broadcast)
            raise ValueError(f"q has shape {q.shape}, q̇ {qd.shape}: ({self.model.nq},), ({self.nv},)")
        np.copyto(self.q_now, q)
        np.copyto(self.qd_now, qd)
        if batch is None and self.geom_model is not None and self.kernels is not None:
            batch = self.gather({oid: CentreOnly(c, (obstacle_radii or {}).get(oid, 0.0))
                                 for oid, c in (obstacle_centres or {}).items()})
            if batch is None:
                raise ValueError("an obstacle centre or radius is not a number (3 for a centre)")
        if self.native is not None:
            if self.native.update():  # (False: it threw; the Python calls below raise)
                if self.geom_model is not None:
                    self.obstacles = {}
                    if batch.ids:
                        self._pairs_compiled(batch, results_read=True)
                return
        if batch is not None:
            obstacle_centres, obstacle_radii = batch.centres(), batch.radii()
        pin.computeAllTerms(m, d, q, qd)   # M (symmetric), nle, J, dJ, bias accelerations
        pos, rot, jac = self.frame_position, self.frame_rotation, self.frame_jacobian
        vel, acc = self.frame_velocity, self.frame_bias
        for i, fid in enumerate(self._fids):
            oMf = pin.updateFramePlacement(m, d, fid)
            pos[i] = oMf.translation
            rot[i] = oMf.rotation
            jac[i] = pin.getFrameJacobian(m, d, fid, _LWA)
            vel[i] = pin.getFrameVelocity(m, d, fid, _LWA).vector
            acc[i] = pin.getFrameClassicalAcceleration(m, d, fid, _LWA).vector
        if self.geom_model is not None:
            if self._primitives_only:
                self._update_distances_primitives(obstacle_centres or {}, obstacle_radii or {},
                                                  batch)
            else:
                self.obstacles = mesh_pairs(self, obstacle_centres or {}, obstacle_radii or {})

    def _update_distances_primitives(self, centres: dict[str, np.ndarray],
                                     radii: dict[str, float],
                                     batch: ObstacleBatch | None = None) -> None:
        """Every pair of every obstacle in one ``computeDistances`` call (the Python path: the
        broad phase's pairs overwritten after, :meth:`_broad_phase`), then the eq. 8 quantities
        of all P pairs of an obstacle with a fixed number of vectorised numpy calls:

            n = (p - c)/‖p - c‖,  rows = [n; -(n x p)] = [n; p x n],
            (v_k, ω_k) = J S_k q̇, (a_k, α_k) = J̇ S_k q̇   (world origin, chain of primitive k),
            n^T J_p = (rows J) ∘ S,   n^T J_p q̇ = rows·(v, ω),
            n^T J̇_p q̇ = rows·(a, α) + n·(ω x (v + ω x p)).
        """
        m, d, gm, gd = self.model, self.data, self.geom_model, self.geom_data
        pin.updateGeometryPlacements(m, d, gm, gd)
        present = []
        for oid, c in centres.items():
            placement = self._obstacle_oMg.get(oid)
            if placement is not None:
                placement.translation = c     # rotation: identity (updateGeometryPlacements)
                present.append((oid, c))
        self.obstacles = {}
        if not present:
            return
        pin.computeDistances(gm, gd)
        if batch is None:   # (the tick's batch holds the obstacles' full state: not rewritten)
            batch = self.gather({oid: CentreOnly(c, radii.get(oid, 0.0)) for oid, c in present})
        if self.kernels is not None:
            self._pairs_compiled(batch)
            return
        S = self._support_f
        U = S * self.qd                       # q̇ restricted to each primitive's chain
        V = fo.matmul(U, d.J.T)               # (v at the world origin; ω) per primitive
        Acc = fo.matmul(U, d.dJ.T)            # (a at the world origin; α) per primitive, q̈ = 0
        skip, lower, centre_of = self._broad_phase(batch)
        for i, (oid, c) in enumerate(present):
            res_k = self._results[oid]
            dist = np.array([r.min_distance for r in res_k])
            p_ = np.array([f() for f in self._nearest1[oid]])
            dist[skip[i]], p_[skip[i]] = lower[i, skip[i]], centre_of[skip[i]]
            self.obstacles[oid] = self._pairs_numpy(np.asarray(c, float), dist, p_, res_k, V,
                                                    Acc, radii.get(oid, 0.0))

    def _broad_phase(self, batch: ObstacleBatch):
        """The pairs a tick leaves to the broad phase (the native update's rule, the same numbers):
        pair p of obstacle i is skipped when the lower bound ‖centre_p - c_i‖ - R_p of its
        primitive's bounding sphere (centre_p, R_p) exceeds the obstacle's reach
        (activation_distance + radius: it would be inactive); its distance is then that bound and
        its witness point the primitive's centre. Returns (skip (K, P), lower (K, P), centres
        (P, 3)). The Python path computes every pair and overwrites the skipped ones."""
        oMg = self.geom_data.oMg
        at = np.array([oMg[int(g)].translation for g in self._pair_geoms]).reshape(-1, 3)
        lower = bound_lower(at, batch.centre, self._bound_radius)
        return lower > (batch.radius + self.activation_distance)[:, None], lower, at

    def _pairs_numpy(self, c, dist, p_, res_k, V, Acc, radius) -> ObstacleDistances:
        """The eq. 8 quantities of one obstacle's pairs with NumPy (the reference)."""
        return pair_quantities(self.data.J, self._support_f, self.activation_distance, c, dist,
                               p_, res_k, V, Acc, radius)

    def _pairs_compiled(self, batch: ObstacleBatch, results_read: bool = False) -> None:
        """The same quantities by the compiled kernel, into the stacked buffers: coal's results
        read once into them and the broad phase applied (unless ``results_read``: the native
        update did both), then one kernel call for every obstacle of ``batch`` (a call costs µs:
        one per obstacle was most of the tick with tens of them)."""
        if results_read:
            far = self.native.far
        else:
            min_distance, nearest = self._min_distance_of, self._nearest_point_of
            for oid, k in zip(batch.ids, batch.index):
                res_k = self._results[oid]
                if res_k:   # (a robot without collision primitives has no pair)
                    self.pair_distance[k] = list(map(min_distance, res_k))
                    np.concatenate(list(map(nearest, res_k)), out=self._witness_flat[oid])
            far = self._far
            if self.pair_names:
                skip, lower, centre_of = self._broad_phase(batch)
                for i, k in enumerate(batch.index):
                    self.pair_distance[k, skip[i]] = lower[i, skip[i]]
                    self.pair_witness[k, skip[i]] = centre_of[skip[i]]
                far[batch.rows] = skip.all(axis=1)
        J, dJ = self.J_world, self.dJ_world     # data.J, data.dJ (each attribute read: a new view)
        S, qd, index = self._support_f, self.qd, batch.index
        ok = self._batch_ok[:len(index)]
        all_ok = self.kernels.obstacle_pairs(
            index, batch.table, far, self.pair_distance, self.pair_witness, J, dJ, S, qd,
            self.activation_distance, self.pair_normal, self.pair_jacobian, self.pair_velocity,
            self.pair_bias, self.pair_active, self._motion, ok)
        if not all_ok:       # a centre on a primitive: the reference (coal's normal)
            for i in np.flatnonzero(~ok):
                oid, k = batch.ids[i], index[i]
                U = S * qd
                ref = self._pairs_numpy(batch.centre[i].copy(), self.pair_distance[k].copy(),
                                        self.pair_witness[k].copy(), self._results[oid],
                                        fo.matmul(U, J.T), fo.matmul(U, dJ.T),
                                        float(batch.radius[i]))
                for name in ("normal", "jacobian", "velocity", "bias", "active"):
                    np.copyto(getattr(self._pair_views[oid], name), getattr(ref, name))
        views = self._pair_views
        self.obstacles = {oid: views[oid] for oid in batch.ids}
