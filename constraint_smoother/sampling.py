"""Conservative sampling of a zero-order-hold preview on the MPC grid t_j = t + j·T.

The raw bound may jump anywhere, also between two grid instants (DESIGN.md: a preview is its
breakpoints, each value holding until the next breakpoint, the last to the end of the horizon).
The MPC only sees samples, so each interval I_j = [t_j, t_{j+1}] (closed: both ends, with a
1e-9 s tolerance) is given every raw value that holds somewhere in it: the value in force at t_j
and every breakpoint inside I_j. A constraint written against *all* of them (or against their
worst one) holds at every instant of I_j, in particular at every 1 ms instant the controller uses.
"""

from __future__ import annotations

import numpy as np

TIME_TOL = 1e-9  # [s] a breakpoint this close to a grid instant counts for both neighbours


def interval_values(times_abs: np.ndarray, values: np.ndarray, t: float, T: float, N: int,
                    reduce) -> np.ndarray:
    """reduce(values holding in I_j) for j = 0..N-1, shape (N,) + values.shape[1:].

    ``times_abs`` (K,) are the preview's breakpoints in absolute time, ``values`` (K, ...) their
    values; ``reduce`` is ``np.minimum`` or ``np.maximum`` (the elementwise worst)."""
    grid = t + T * np.arange(N)
    seg = np.maximum(np.searchsorted(times_abs, grid + TIME_TOL, side="right") - 1, 0)
    out = values[seg].copy()
    for i in range(len(times_abs)):
        x = (times_abs[i] - t) / T
        j_hi = int(np.floor(x + TIME_TOL / T))          # interval containing the breakpoint
        j_lo = int(np.ceil(x - TIME_TOL / T)) - 1        # interval ending at it
        j_lo, j_hi = max(j_lo, 0), min(j_hi, N - 1)
        if j_hi >= j_lo and j_hi >= 0:
            out[j_lo:j_hi + 1] = reduce(out[j_lo:j_hi + 1], values[i])
        # a breakpoint before t: the value in force at t is values[seg[0]] already
    return out


def grid_values(times_abs: np.ndarray, values: np.ndarray, t: float, T: float, N: int) -> np.ndarray:
    """The raw value in force at t_j = t + j·T, j = 0..N (the MPC's reference x^m_j)."""
    grid = t + T * np.arange(N + 1)
    seg = np.maximum(np.searchsorted(times_abs, grid + TIME_TOL, side="right") - 1, 0)
    return values[seg]
