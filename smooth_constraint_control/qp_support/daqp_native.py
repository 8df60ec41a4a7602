"""DAQP's own C entry point for compiled callers: ``daqp_quadprog(result, problem, settings)``.

``daqp.solve`` (DAQP's Python interface) fills DAQP's three structs from its arguments on every
call, allocates x and λ and returns a dict: ≈ 3 µs of its ≈ 9 µs on the controller's QP, where
DAQP itself (set-up and solve, its own timers) takes ≈ 6 µs (benchmarks/controller_tick.py,
``floor_daqp_c``). A caller that keeps its QP in fixed buffers can fill the structs once, over
those buffers, and call the same C function from compiled code each tick
(whole_body_controller.compiled): same function, same inputs, the same x and λ bit for bit
(test/test_daqp_native.py).

The function is the one exported by the daqp extension module itself (no second copy of DAQP).
The struct layouts are those of DAQP 0.11.0's headers (``types.h``: DAQPProblem, DAQPSettings;
``api.h``: DAQPResult): :func:`available` is False for any other installed version, and callers
then take ``daqp.solve``.
"""

from __future__ import annotations

import ctypes
import functools
from importlib import metadata

import daqp
import numpy as np

#: the daqp versions whose struct layouts are the ones below
SUPPORTED_VERSIONS = ("0.11.0",)

_D, _I, _P = ctypes.c_double, ctypes.c_int, ctypes.c_void_p


class Problem(ctypes.Structure):
    """DAQPProblem: min ½ x'Hx + f'x s.t. blower ≤ A x ≤ bupper (ms = 0: no simple bounds)."""

    _fields_ = [("n", _I), ("m", _I), ("ms", _I), ("H", _P), ("f", _P), ("A", _P),
                ("bupper", _P), ("blower", _P), ("sense", _P), ("break_points", _P), ("nh", _I),
                ("problem_type", _I)]


class Settings(ctypes.Structure):
    """DAQPSettings (defaults from DAQP's ``daqp_default_settings``)."""

    _fields_ = [*((k, _D) for k in ("primal_tol", "dual_tol", "zero_tol", "pivot_tol",
                                    "progress_tol")),
                ("cycle_tol", _I), ("iter_limit", _I),
                *((k, _D) for k in ("fval_bound", "eps_prox", "eta_prox", "rho_soft", "rel_subopt",
                                    "abs_subopt", "sing_tol", "refactor_tol", "time_limit",
                                    "w_soft")),
                ("eq_reduction", _I), ("presolve", _I)]


class Result(ctypes.Structure):
    """DAQPResult: x and λ point to the caller's arrays; exitflag 1 = optimal."""

    _fields_ = [("x", _P), ("lam", _P), ("fval", _D), ("soft_slack", _D), ("exitflag", _I),
                ("iter", _I), ("nodes", _I), ("solve_time", _D), ("setup_time", _D)]


#: a Result viewed as int32 words (for compiled readers): exitflag, iter, and the first word
#: after the x and λ pointers (the values DAQP writes); viewed as float64: its two timers [s]
RESULT_EXITFLAG, RESULT_ITER = Result.exitflag.offset // 4, Result.iter.offset // 4
RESULT_VALUES = Result.fval.offset // 4
RESULT_SOLVE_TIME, RESULT_SETUP_TIME = Result.solve_time.offset // 8, Result.setup_time.offset // 8
#: the problem struct as int32 words: its row count m (a caller that solves the first m rows of
#: its buffers sets it before each call)
PROBLEM_M = Problem.m.offset // 4


@functools.cache
def available() -> bool:
    """The installed daqp is a version whose structs are the ones above, exports the C API, and
    the call through them agrees with ``daqp.solve`` (:func:`agrees_with_daqp_solve`)."""
    try:
        if metadata.version("daqp") not in SUPPORTED_VERSIONS:
            return False
        _library()
    except (metadata.PackageNotFoundError, ImportError, OSError, AttributeError):
        return False
    return agrees_with_daqp_solve()


@functools.cache
def _library():
    """The daqp extension module's own shared object (already loaded: the same copy of DAQP)."""
    lib = ctypes.CDLL(daqp.__file__)
    for name in ("daqp_quadprog", "daqp_default_settings"):
        getattr(lib, name)     # AttributeError if DAQP's C API is not exported
    return lib


class NativeQP:
    """The structs of one QP over the caller's fixed arrays, and the function's address.

    H (n, n), f (n,), A (m, n) C-contiguous float64; upper, lower (m,) float64; sense (m,) intc;
    x (n,), lam (m,) float64, written by DAQP. The arrays must outlive this object and never be
    reallocated (their addresses are in the structs). ``settings``: DAQPSettings fields to change
    from DAQP's defaults (those ``daqp.solve`` takes as keywords, e.g. ``primal_tol``)."""

    def __init__(self, H, f, A, upper, lower, sense, x, lam, settings: dict | None = None):
        lib = _library()
        m, n = A.shape
        arrays = (H, f, A, upper, lower, x, lam)
        if not all(a.dtype == np.float64 and a.flags.c_contiguous for a in arrays) \
                or sense.dtype != np.intc or not sense.flags.c_contiguous \
                or H.shape != (n, n) or f.shape != (n,) or x.shape != (n,) \
                or any(a.shape != (m,) for a in (upper, lower, sense, lam)):
            raise ValueError("NativeQP: arrays of the wrong shape, type or layout")
        self._arrays = (*arrays, sense)    # kept alive with the structs that point to them
        # the three structs in one buffer of int64 words: [problem | settings | result]
        words = [(ctypes.sizeof(s) + 7) // 8 for s in (Problem, Settings, Result)]
        self.memory = np.zeros(sum(words), np.int64)
        base = self.memory.ctypes.data
        at = np.cumsum([0, *words]) * 8
        self.problem = Problem.from_address(base + int(at[0]))
        self.settings = Settings.from_address(base + int(at[1]))
        self.result = Result.from_address(base + int(at[2]))
        p = self.problem
        p.n, p.m, p.ms, p.nh, p.problem_type = n, m, 0, 0, 0
        p.H, p.f, p.A = H.ctypes.data, f.ctypes.data, A.ctypes.data
        p.bupper, p.blower, p.sense = upper.ctypes.data, lower.ctypes.data, sense.ctypes.data
        lib.daqp_default_settings(ctypes.byref(self.settings))
        for key, value in (settings or {}).items():
            if key not in dict(Settings._fields_):
                raise ValueError(f"NativeQP: DAQP has no setting '{key}'")
            setattr(self.settings, key, value)
        self.result.x, self.result.lam = x.ctypes.data, lam.ctypes.data
        #: [function, result, problem, settings] addresses (int64), for the compiled call
        self.pointers = np.array([ctypes.cast(lib.daqp_quadprog, ctypes.c_void_p).value,
                                  ctypes.addressof(self.result), ctypes.addressof(self.problem),
                                  ctypes.addressof(self.settings)], np.int64)
        #: the result struct as int32 words (RESULT_EXITFLAG, RESULT_ITER)
        self.result_words = self.memory[at[2] // 8:].view(np.int32)
        #: the problem struct as int32 words (PROBLEM_M: the rows solved, at most A's)
        self.problem_words = self.memory[:at[1] // 8].view(np.int32)

    def solve(self) -> int:
        """One call from Python (tests, the self-check of :func:`agrees_with_daqp_solve`): the
        exit flag. The result's values are zeroed first, as ``daqp.solve``'s are."""
        self.result_words[RESULT_VALUES:] = 0
        fn = ctypes.CFUNCTYPE(None, _P, _P, _P)(int(self.pointers[0]))
        fn(*(int(a) for a in self.pointers[1:]))
        return int(self.result.exitflag)


def agrees_with_daqp_solve() -> bool:
    """The C call through these structs gives ``daqp.solve``'s x, λ and iterations on a small QP
    with an equality, an active and an inactive bound (a self-check before a caller relies on
    the layouts: a daqp 0.11.0 built otherwise, e.g. in single precision, fails it)."""
    H = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]])
    f = np.array([-1.0, 2.0, -3.0])
    A = np.array([[1.0, 1.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, -1.0]])
    upper, lower = np.array([1.0, 0.1, 5.0]), np.array([1.0, -5.0, -5.0])
    sense = np.array([5, 0, 0], np.intc)
    x, lam = np.empty(3), np.empty(3)
    settings = {"primal_tol": 1e-9}
    try:
        qp = NativeQP(H, f, A, upper, lower, sense, x, lam, settings)
        flag = qp.solve()
        want_x, _fval, want_flag, info = daqp.solve(H, f, A, upper, lower, sense.copy(), **settings)
    except Exception:  # noqa: BLE001 - any failure: not usable
        return False
    return (flag == want_flag == 1 and x.tobytes() == want_x.tobytes()
            and lam.tobytes() == info["lam"].tobytes() and qp.result.iter == info["iterations"])
