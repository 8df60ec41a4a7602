"""The eq. 8 quantities of the robot-primitive / obstacle-centre pairs, one obstacle at a time:
the values (:class:`ObstacleDistances`), the layout of RobotState's stacked buffers
(:data:`PAIR_BUFFERS`, which the compiled kernel and the native update write in place), and the
NumPy reference (:func:`pair_quantities`) that the compiled kernel (``compiled.obstacle_pairs``)
equals. The derivation is in :mod:`.robot_state`'s module docstring.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from smooth_constraint_control.qp_support import fixed_order as fo


@dataclass
class ObstacleDistances:
    """Robot-primitive to obstacle-centre distances of one obstacle (one entry per pair)."""

    distance: np.ndarray   # (P,) distance primitive - centre [m] (subtract the radius for d)
    normal: np.ndarray     # (P, 3) unit, from the obstacle centre to the robot
    witness: np.ndarray    # (P, 3) robot witness points [m]
    jacobian: np.ndarray   # (P, nv) n^T J_p
    velocity: np.ndarray   # (P,) n^T J_p q̇ [m/s]
    bias: np.ndarray       # (P,) n^T J̇_p q̇ [m/s²]
    active: np.ndarray     # (P,) bool: computed (inside the activation distance)


#: the stacked eq. 8 buffers of RobotState, (K obstacles, P pairs, *tail): name -> (tail, dtype)
PAIR_BUFFERS = {"pair_distance": ((), float), "pair_witness": ((3,), float),
                "pair_normal": ((3,), float), "pair_jacobian": (("nv",), float),
                "pair_velocity": ((), float), "pair_bias": ((), float), "pair_active": ((), bool)}


def pair_quantities(Jw, S, activation_distance, c, dist, p_, res_k, V, Acc,
                    radius) -> ObstacleDistances:
    """The eq. 8 quantities of one obstacle's pairs with NumPy: ``Jw`` Pinocchio's WORLD joint
    Jacobian, ``S`` the support masks (P, nv) as floats, ``c`` the centre, ``dist`` / ``p_`` coal's
    distances and witness points, ``res_k`` its results (their normals where the centre is on a
    primitive), ``V`` / ``Acc`` the (v, ω) / (a, α) of each primitive's chain at the world origin."""
    n_ = p_ - c
    nn = np.sqrt(np.einsum("ij,ij->i", n_, n_))
    if nn.min() < 1e-9:  # the centre is on/inside a primitive: coal's normal (robot -> obstacle)
        for i in np.flatnonzero(nn < 1e-9):
            n_[i] = -np.asarray(res_k[i].normal)
            nn[i] = 1.0
    n_ /= nn[:, None]
    rows = np.empty((len(dist), 6))
    rows[:, :3] = n_
    np.einsum("ijk,pj,pk->pi", EPS, p_, n_, out=rows[:, 3:])   # p x n = -(n x p)
    jac = fo.matmul(rows, Jw)
    jac *= S                                                    # n^T J_p
    vel = np.einsum("pi,pi->p", rows, V)                        # n^T J_p q̇
    w = V[:, 3:]
    vp = V[:, :3] + np.einsum("ijk,pj,pk->pi", EPS, w, p_)      # witness point velocity
    wxv = np.einsum("ijk,pj,pk->pi", EPS, w, vp)
    bias = np.einsum("pi,pi->p", rows, Acc) + np.einsum("pi,pi->p", n_, wxv)
    active = dist - radius < activation_distance
    return ObstacleDistances(distance=dist, normal=n_, witness=p_, jacobian=jac, velocity=vel,
                             bias=bias, active=active)


def bound_lower(centres_p: np.ndarray, centres: np.ndarray, bound_radius: np.ndarray) -> np.ndarray:
    """(K, P) broad-phase lower bounds ‖centre_p - c_k‖ - R_p on the distance from primitive p
    (its bounding sphere: centre_p (P, 3), R_p (P,)) to obstacle centre c_k (K, 3), written
    term by term as the native update's C++ computes it (the same bits)."""
    gap = centres_p[None, :, :] - centres[:, None, :]
    dx, dy, dz = gap[..., 0], gap[..., 1], gap[..., 2]
    return np.sqrt(dx * dx + dy * dy + dz * dz) - bound_radius


def mesh_pairs(state, centres: dict, radii: dict) -> dict[str, ObstacleDistances]:
    """The pairs of a RobotState with meshes (the Panda): the bounding-sphere broad phase, then
    coal per pair within reach (the others: infinite distance, inactive); {id: its pairs}."""
    m, d, gm, gd = state.model, state.data, state.geom_model, state.geom_data
    pin.updateGeometryPlacements(m, d, gm, gd)
    present = {oid: np.asarray(c, float) for oid, c in centres.items() if oid in state._obstacle_geom}
    for oid, c in present.items():
        state._obstacle_oMg[oid].translation = c
    # bounding-sphere broadphase (mesh pairs are expensive): primitive centres from the
    # joint placements
    H = np.array([X.homogeneous for X in d.oMi])[state._pair_joint]
    centres_g = H[:, :3, 3] + np.einsum("kij,kj->ki", H[:, :3, :3], state._geom_offset)
    lower = bound_lower(centres_g, np.array(list(present.values())).reshape(-1, 3),
                        state._bound_radius)
    Jw, dJw = d.J, d.dJ
    qd = state.qd
    P = len(state.pair_names)
    obstacles = {}
    for i, (oid, c) in enumerate(present.items()):
        first = state._pairs[oid].start
        cand = np.flatnonzero(lower[i] < state.activation_distance + radii.get(oid, 0.0))
        res_k = [pin.computeDistance(gm, gd, first + int(k)) for k in cand]
        dist = np.full(P, np.inf)
        nrm = np.zeros((P, 3))
        wit = np.zeros((P, 3))
        jac = np.zeros((P, state.nv))
        vel = np.zeros(P)
        bias = np.zeros(P)
        if len(cand):
            dl = [r.min_distance for r in res_k]
            p_ = np.array([r.getNearestPoint1() for r in res_k])
            n_ = p_ - c
            nn = np.sqrt(np.einsum("ij,ij->i", n_, n_))
            inside = nn < 1e-9
            if inside.any():  # the centre is on/inside a primitive: coal's normal (robot -> obstacle)
                for i in np.flatnonzero(inside):
                    n_[i] = -np.asarray(res_k[i].normal)
                nn = np.where(inside, 1.0, nn)
            n_ /= nn[:, None]
            S = state._support[cand]
            nv = state.nv
            rows = np.hstack([n_, -np.einsum("ijk,pj,pk->pi", EPS, n_, p_)])  # [n; -(n x p)]
            R = fo.matmul(rows, np.hstack([Jw, dJw]))
            jk = R[:, :nv] * S                            # n^T J_p
            # n^T J̇_p q̇ = [n; -(n x p)]^T J̇ S q̇ + n^T(ω x v_p)  (a_p formula above)
            V = fo.matmul(S * qd, Jw.T)                   # (v at the world origin, ω) per primitive
            w = V[:, 3:]
            vp = V[:, :3] + np.einsum("ijk,pj,pk->pi", EPS, w, p_)  # witness point velocity
            bias[cand] = fo.matmul(R[:, nv:] * S, qd) + np.einsum("ijk,pi,pj,pk->p", EPS, n_, w, vp)
            jac[cand] = jk
            vel[cand] = fo.matmul(jk, qd)
            dist[cand] = dl
            nrm[cand] = n_
            wit[cand] = p_
        active = dist - radii.get(oid, 0.0) < state.activation_distance
        obstacles[oid] = ObstacleDistances(
            distance=dist, normal=nrm, witness=wit, jacobian=jac, velocity=vel, bias=bias,
            active=active)
    return obstacles


def _levi_civita() -> np.ndarray:
    e = np.zeros((3, 3, 3))
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        e[i, j, k], e[i, k, j] = 1.0, -1.0
    return e


EPS = _levi_civita()  # cross products as one einsum: (a x b)_i = ε_ijk a_j b_k
