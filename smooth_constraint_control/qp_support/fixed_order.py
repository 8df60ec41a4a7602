"""Products of small dense arrays without BLAS, so that a run gives the same bits on every CPU.

NumPy's ``@`` and ``dot`` on float64 call OpenBLAS, which picks its kernel for the CPU when it
loads (``OPENBLAS_CORETYPE`` overrides the choice); a kernel with FMA and one without round even a
3×3 product differently, and the closed loop carries a last-bit difference of one tick into every
later number. Every product whose result reaches a torque, a smoothed bound or a recorded value
goes through here instead: ``np.einsum`` without ``optimize`` never calls BLAS and sums in its own
loops, compiled for NumPy's baseline instruction set and not dispatched per CPU, so its result is
the same on any x86-64 machine (test_portable_numerics.py runs the closed loop under five BLAS
kernels and NumPy's dispatch narrowed to x86-64-v2, bit-identical). The compiled hot paths
(numba, the C++ model update) write their sums as loops and need none of this.
"""

from __future__ import annotations

import math

import numpy as np

_SPECS = {(2, 2): "ij,jk->ik", (2, 1): "ij,j->i", (1, 2): "j,jk->k", (1, 1): "i,i->"}


def matmul(a, b, out=None):
    """a @ b for 1-D and 2-D float arrays (``out``: the result's array, as ``np.matmul``'s)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    try:
        spec = _SPECS[(a.ndim, b.ndim)]
    except KeyError:
        raise ValueError(f"matmul of {a.ndim}-D and {b.ndim}-D arrays: 1-D or 2-D only") from None
    if out is None:
        return np.einsum(spec, a, b)
    return np.einsum(spec, a, b, out=out)


def dot(a, b) -> float:
    """aᵀb of two vectors, as a float."""
    return float(np.einsum("i,i->", np.asarray(a, dtype=float), np.asarray(b, dtype=float)))


def norm(x) -> float:
    """‖x‖₂ of a vector."""
    return math.sqrt(dot(x, x))
