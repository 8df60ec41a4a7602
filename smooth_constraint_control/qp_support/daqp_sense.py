"""DAQP's constraint flags (``sense``), shared by the controller's and the smoother's DAQP solves.

DAQP reads a per-row integer: ACTIVE (1) starts the row in the working set (a warm start), LOWER
(2) says at which bound, IMMUTABLE (4) with ACTIVE makes it an equality, SOFT (8) lets the row
be violated at the quadratic cost of its normalised slack over ``rho_soft``. Its duals are signed:
λ < 0 on an active lower bound, λ > 0 on an active upper one.
"""

from __future__ import annotations

import numpy as np

OPTIMAL = 1                       # daqp exit flag of a solved problem
SOFT_OPTIMAL = 2                  # ... solved with soft rows violated
ACTIVE, LOWER, IMMUTABLE, SOFT = 1, 2, 4, 8
EQUALITY = ACTIVE | IMMUTABLE


def active_set(lam: np.ndarray) -> np.ndarray:
    """The sense flags of a solution's active set, from its duals: the next solve's warm start."""
    lam = np.asarray(lam, float)
    return np.where(lam < 0, ACTIVE | LOWER, np.where(lam > 0, ACTIVE, 0)).astype(np.intc)
