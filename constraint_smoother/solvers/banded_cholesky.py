"""H x = b for H symmetric positive definite of bandwidth k, by the banded Cholesky H = UᵀU in one
fixed order of operations: the same bits on every CPU.

The linear solve of every iteration of the banded box QP (:mod:`.banded_box_qp`, eq. 19-20 and
the force-limit MPC of eq. 14). LAPACK's ``dpbsv`` computes the same factorisation, but OpenBLAS
runs its inner products and updates (``dsyr``, ``dtbsv``) on kernels chosen for the CPU at load
time (``OPENBLAS_CORETYPE``), which round differently: the smoothed sphere of Table I's E2 moved
by 3.7e-8 m between the Haswell and the SkylakeX kernel of one machine, and the closed loop
carried it into every metric. Here each sum runs from the lowest index up, no step is fused or
vectorised (numba without ``fastmath`` keeps IEEE order; Python's floats are the same doubles),
so the compiled loop (:mod:`.compiled_box_qp`) and the NumPy reference get the same x on any
x86-64 CPU (``test_portable_numerics.py``). Cost O(n k²). The smoother tick with it
(``benchmarks/smoother_tick.py --N 150 --reps 2 --duration 4 --method mpc_dynamic``, two runs
interleaved with the same code on ``dpbsv``): compiled, median 0.43 ms / p99 0.67-0.77 ms against
0.41-0.57 / 0.75-1.07 ms; the NumPy reference loop (numba not installed), where this runs as
Python, 1.45-1.51 / 6.7-6.9 ms against 0.67 / 1.6-2.2 ms.

Storage: LAPACK's upper band, ``ab[k - d, j] = H[j - d, j]`` (d = 0..k); the factorisation
overwrites it with U in the same places. The algorithm (column j of U from the columns before it):

    U[i, j] = (H[i, j] - Σ_{p=max(0, j-k)}^{i-1} U[p, i] U[p, j]) / U[i, i]     for j-k ≤ i < j
    U[j, j] = √(H[j, j] - Σ_{p=max(0, j-k)}^{j-1} U[p, j]²)
    Uᵀ y = b (forward), U x = y (backward)

A pivot that is not > 0 (or NaN) means H is not positive definite: False, as LAPACK's info > 0.
"""

from __future__ import annotations

import math


def solve_in_place(ab, m: int, x) -> bool:
    """Factor the leading m columns of the upper band ``ab`` ((k+1, ≥ m), float64, overwritten by
    U) and overwrite ``x[:m]`` with H⁻¹ x[:m]. False (x partly overwritten) if H is not positive
    definite. Plain loops: compiled by :mod:`.compiled_box_qp`, run as they are by the reference."""
    k = ab.shape[0] - 1
    for j in range(m):
        top = max(0, j - k)
        for i in range(top, j):
            s = ab[k - (j - i), j]
            for p in range(top, i):
                s -= ab[k - (i - p), i] * ab[k - (j - p), j]
            ab[k - (j - i), j] = s / ab[k, i]
        s = ab[k, j]
        for p in range(top, j):
            s -= ab[k - (j - p), j] * ab[k - (j - p), j]
        if not s > 0.0:
            return False
        ab[k, j] = math.sqrt(s)
    for j in range(m):                       # Uᵀ y = b
        s = x[j]
        for p in range(max(0, j - k), j):
            s -= ab[k - (j - p), j] * x[p]
        x[j] = s / ab[k, j]
    for i in range(m - 1, -1, -1):           # U x = y
        s = x[i]
        for j in range(i + 1, min(m, i + k + 1)):
            s -= ab[k - (j - i), j] * x[j]
        x[i] = s / ab[k, i]
    return True
