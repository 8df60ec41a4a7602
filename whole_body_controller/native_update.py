"""The model update of one tick (:meth:`RobotState.update <.robot_state.RobotState.update>`) in
one C call: the optional extension ``whole_body_controller._model_update``
(``native/model_update.cpp``, built by setup.py when a compiler and the cmeel headers are there).

It calls the same Pinocchio and coal functions as the Python path (``computeAllTerms`` with M
symmetrised as the binding does, each frame's placement, LOCAL_WORLD_ALIGNED Jacobian, velocity
and classical acceleration, the geometry placements, then per present obstacle the broad phase
and ``computeDistance`` for the pairs it keeps, their distances and robot witness points) on the
state's own Pinocchio objects and into its own buffers: the same numbers bit for bit (test_native_model_update.py), without the ~20
binding calls and the per-pair result reads of the Python path (benchmarks/controller_tick.py).
The eq. 8 pair quantities stay with the compiled kernel (:mod:`.compiled`). Without the
extension (:func:`available` is False) every tick takes the Python path.
"""

from __future__ import annotations

import ctypes
import warnings

import coal
import numpy as np
import pinocchio

#: the layout of the extension's make_context and Context (model_update.cpp's ABI): a build from
#: an older source (the .so is built in place and not tracked) is not used
ABI = 3

try:  # the extension is optional: a machine without a compiler runs the Python path
    from . import _model_update
except ImportError:  # pragma: no cover - depends on the build
    _model_update = None


def _matches_this_install() -> bool:
    """The extension's ABI is this module's, and it was built against the headers of the pin and
    coal that are imported (a `pip install -U pin` without a rebuild: the Python path)."""
    try:
        abi, pin_version, coal_version = _model_update.build_info()
    except AttributeError:    # built from a source before build_info
        return False
    return (abi, pin_version, coal_version) == (ABI, pinocchio.__version__, coal.__version__)


if _model_update is not None and not _matches_this_install():
    warnings.warn("whole_body_controller._model_update was built from another source or against "
                  "another pin/coal: not used (pip install -e . rebuilds it)", RuntimeWarning,
                  stacklevel=2)
    _model_update = None


def available() -> bool:
    """True if the extension was built, imports, and matches this source and this pin/coal."""
    return _model_update is not None


def create(state):
    """The native update of ``state`` (a RobotState it covers: no obstacle, or primitives with
    the compiled pair kernel), or None without the extension or if it disagrees with the Python
    calls on a probe state (:func:`agrees_with_python`; then a RuntimeWarning)."""
    if _model_update is None:
        return None
    try:    # (a pin module of another build: Boost.Python finds no converter to its objects)
        native = state.native = NativeUpdate(state)
        agrees = agrees_with_python(state)
        why = "disagrees with Pinocchio's Python calls (built against other headers?)"
    except Exception as exc:  # noqa: BLE001 - any failure here leaves the Python path
        native, agrees, why = None, False, f"cannot bind this state ({type(exc).__name__}: {exc})"
    finally:
        state.native = None
    if agrees:
        return native
    warnings.warn(f"the native model update {why}: using the Python path", RuntimeWarning,
                  stacklevel=3)
    return None


#: the RobotState buffers the native update writes (agrees_with_python compares them)
OUTPUTS = ("M", "h", "J_world", "dJ_world", "frame_position", "frame_rotation", "frame_jacobian",
           "frame_velocity", "frame_bias", "pair_distance", "pair_witness")


def agrees_with_python(state) -> bool:
    """One probe state (q between the limits, q̇ ≠ 0, each obstacle near the arm) through the
    state's native update and through the Python calls: the same numbers (to 1e-12; measured:
    bit for bit). Guards against an extension whose view of the objects is not the wheels'."""
    lo, hi = state.robot.limits.q_min, state.robot.limits.q_max
    q = np.where(np.isfinite(lo) & np.isfinite(hi), 0.3 * lo + 0.7 * hi, 0.3)
    qd = np.linspace(0.2, -0.3, state.nv)
    centres = {oid: np.array([0.3, 0.1 * k, 0.6]) for k, oid in enumerate(state.obstacle_ids)}
    radii = dict.fromkeys(state.obstacle_ids, 0.05)
    state.update(q, qd, centres, radii)
    got = [np.array(getattr(state, name)) for name in OUTPUTS]
    native, state.native = state.native, None
    try:
        state.update(q, qd, centres, radii)
    finally:
        state.native = native
    agrees = all(np.allclose(g, getattr(state, name), rtol=1e-12, atol=1e-12)
                 for g, name in zip(got, OUTPUTS))
    state.clear_pairs()                       # no probe values left in the rows
    return agrees


def rotation_error_address() -> int:
    """The address of ``scc_rotation_error(R_ref, R, out)``: out = log3(R_ref R^T) by
    Pinocchio (row-major 3x3 inputs), called from the compiled QP build (:mod:`.compiled`)."""
    return int(_model_update.rotation_error_address())


class NativeUpdate:
    """One :class:`RobotState`'s context in the extension: its Pinocchio objects, frames, pairs
    and buffers, fixed at construction; this object holds every one of them (the C++ side keeps
    their addresses), not the state."""

    def __init__(self, state):
        if _model_update is None:
            raise ImportError("whole_body_controller._model_update was not built")
        K = len(state.obstacle_ids)
        #: per obstacle, after an update: every pair beyond its reach (broad phase)
        self.far = np.zeros(K, dtype=np.uint8)
        geometry = state.geom_model is not None
        buffers = (state.q_now, state.qd_now, state.frame_position, state.frame_rotation,
                   state.frame_jacobian, state.frame_velocity, state.frame_bias,
                   state.obstacle_table, state.obstacle_present, state.pair_distance,
                   state.pair_witness, self.far)
        for b in buffers:
            if not (b.flags.c_contiguous and b.flags.writeable):
                raise ValueError("the native update needs C-contiguous writeable buffers")
        objects = (state.model, state.data, state.geom_model if geometry else None,
                   state.geom_data if geometry else None)
        self._held = (objects, buffers)       # alive as long as the context that points to them
        # what Python sees of the objects, which the C++ side compares before it writes anything
        expect = [state.model.nq, state.nv, state.M.ctypes.data,
                  len(state.geom_data.distanceResults) if geometry else 0]
        self._context = _model_update.make_context(
            *objects, [int(f) for f in state._fids],
            [int(state._obstacle_geom[oid]) for oid in state.obstacle_ids] if geometry else [],
            [state._pairs[oid].start for oid in state.obstacle_ids] if geometry else [],
            len(state.pair_names), [int(g) for g in state._pair_geoms] if geometry else [],
            [float(r) for r in state._bound_radius] if geometry else [],
            float(state.activation_distance), [b.ctypes.data for b in buffers], expect)
        # PYFUNCTYPE: called with the GIL held (the buffers change in one step for other threads)
        update = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_void_p)(_model_update.update_address())
        context = ctypes.c_void_p(self._context)
        self._call = lambda: update(context)

    def __del__(self):
        context, self._context = getattr(self, "_context", None), None
        if context and _model_update is not None:
            _model_update.free_context(context)

    def update(self) -> bool:
        """One tick for the state's (q, q̇) (its ``q_now``, ``qd_now``) and its obstacle table
        (the rows flagged present: RobotState.gather): the state's frame buffers (and its pair
        distance/witness rows of those obstacles, :attr:`far`) written. False if Pinocchio or
        coal threw (the caller then runs the Python path, which raises the error)."""
        return not self._call()
