"""The obstacle model of eq. 16 in the basis of uniform cubic B-spline control points.

Eq. 16 is a triple integrator whose jerk input is held over each step T. Its trajectories are
exactly the C² piecewise cubics with a knot every T, i.e. the uniform cubic B-splines
x(t) = Σ_i P_i B_i(t). On segment j (t ∈ [t_j, t_j + T]) the curve depends on P_j..P_{j+3}:

    x_j = (P_j + 4 P_{j+1} + P_{j+2}) / 6,   ẋ_j = (P_{j+2} - P_j) / (2T),
    ẍ_j = (P_j - 2 P_{j+1} + P_{j+2}) / T²,  u_j = (-P_j + 3 P_{j+1} - 3 P_{j+2} + P_{j+3}) / T³

so the state now (x_0, ẋ_0, ẍ_0) fixes P_0, P_1, P_2 and every later control point is one more
input. This is a change of basis of eq. 17-18 (same trajectories, same cost); its use here is the
convex-hull property: segment j lies between the smallest and the largest of P_j..P_{j+3}, so
bounding the control points bounds the curve at *every* instant of the segment.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def state_to_points(x, v, a, T: float) -> np.ndarray:
    """Control points P_0, P_1, P_2 of the spline whose segment 0 starts at state (x, ẋ, ẍ)."""
    return np.array([x - v * T + a * T**2 / 3, x - a * T**2 / 6, x + v * T + a * T**2 / 3])


def points_to_states(P: np.ndarray, T: float):
    """(x, ẋ, ẍ) at the knots j = 0..len(P) - 3 from the control points P (len(P), ...)."""
    x = (P[:-2] + 4 * P[1:-1] + P[2:]) / 6
    v = (P[2:] - P[:-2]) / (2 * T)
    a = (P[:-2] - 2 * P[1:-1] + P[2:]) / T**2
    return x, v, a


def position_rows(N: int) -> sp.csr_matrix:
    """(N, N+3): x_j for j = 1..N from P_0..P_{N+2} (the positions the cost of eq. 19 tracks)."""
    rows = np.repeat(np.arange(N), 3)
    cols = (np.arange(1, N + 1)[:, None] + np.arange(3)[None, :]).ravel()
    vals = np.tile([1 / 6, 4 / 6, 1 / 6], N)
    return sp.csr_matrix((vals, (rows, cols)), shape=(N, N + 3))


def jerk_rows(N: int) -> sp.csr_matrix:
    """(N, N+3): T³ u_j for j = 0..N-1 (the third differences of the control points)."""
    rows = np.repeat(np.arange(N), 4)
    cols = (np.arange(N)[:, None] + np.arange(4)[None, :]).ravel()
    vals = np.tile([-1.0, 3.0, -3.0, 1.0], N)
    return sp.csr_matrix((vals, (rows, cols)), shape=(N, N + 3))


def point_bounds(segment_bound: np.ndarray) -> np.ndarray:
    """Bound of every control point P_0..P_{N+2} from per-segment lower bounds (N, ...): the
    largest bound of the segments containing it (P_k is in segments k-3..k); -inf for none."""
    N = segment_bound.shape[0]
    tail = segment_bound.shape[1:]
    pad = np.concatenate([np.full((3,) + tail, -np.inf), segment_bound,
                          np.full((3,) + tail, -np.inf)])
    out = np.full((N + 3,) + tail, -np.inf)
    for d in range(4):
        out = np.maximum(out, pad[3 - d:3 - d + N + 3])
    return out
