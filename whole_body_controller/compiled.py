"""The compiled hot path of the tick (numba, optional): the arithmetic of the reference pieces
written as loops over preallocated buffers, so a tick calls a few compiled functions instead of
~150 NumPy functions (each ~1 µs of Python overhead on a 7-joint arm: `make bench`'s profile of
one tick, docs/bench.md).

Each kernel keeps its reference's order of operations (the sums of the small matrix products are
sequential where NumPy calls BLAS, so the results agree to ~1e-15 relative, not bit for bit;
test/test_controller_compiled.py checks the torques of the closed loop to 1e-9 N m):

- ``obstacle_pairs`` (:mod:`.compiled_pairs`): the eq. 8 quantities of every robot primitive
  for every obstacle of the tick in one call (``RobotState._update_distances_primitives``);
- :func:`build_qp`: every task's cost term (eq. 10) and every constraint's per-tick rows
  (eq. 2, 4-6, 8, 9/12, rigid contact) into the QPProblem's buffers: each piece's own ``kernel``
  (in its module, beside the ``add`` / ``write`` it mirrors; :data:`PIECES`) on the numbers it
  packs, compiled here, called in turn on the tick's arrays (:class:`BuildArgs`);
- the DAQP kernels (:mod:`.compiled_daqp`): :func:`daqp_prepare` / :func:`active_set`, the checks,
  clipped bounds and DAQP sense flags around ``daqp.solve`` (``DaqpSolver.solve``);
  :func:`daqp_compact` / :func:`daqp_solve` / :func:`daqp_relaxed`: DAQP's C ``daqp_quadprog`` on
  the rows of those buffers that can bind, warm then cold as ``DaqpSolver.solve`` and
  ``_solve_relaxed`` (qp_support.daqp_native), called through its address (call_c).

Numba is imported here only (the pieces' kernels are plain Python in numba's subset);
:mod:`.compiled_build` loads this module when numba is installed.
"""

from __future__ import annotations

import numba
from numba.core import types
from numba.experimental import structref
from smooth_constraint_control.qp_support.native_call import call_c

from . import compiled_daqp, compiled_pairs
from .constraints.contact_force_bound import ContactForceBound
from .constraints.coupled_force_bound import CoupledForceBound
from .constraints.equation_of_motion import EquationOfMotion
from .constraints.joint_position_limit import JointPositionLimit
from .constraints.joint_velocity_limit import JointVelocityLimit
from .constraints.obstacle_avoidance import ObstacleAvoidance
from .constraints.rigid_contact import RigidContact
from .references import SinusoidReference
from .tasks.contact_force_task import ContactForceTask
from .tasks.frame_task import FrameTask
from .tasks.min_jerk_task import MinJerkTask
from .tasks.posture_task import PostureTask
from .tasks.regularization import Regularization

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")
#: the eq. 8 kernel and the DAQP kernels, kernels of this module (load_kernels)
obstacle_pairs = compiled_pairs.obstacle_pairs
daqp_prepare, daqp_compact, daqp_solve = (compiled_daqp.daqp_prepare, compiled_daqp.daqp_compact,
                                          compiled_daqp.daqp_solve)
daqp_relaxed, active_set, _finite = (compiled_daqp.daqp_relaxed, compiled_daqp.active_set,
                                     compiled_daqp._finite)

#: the pieces of the compiled tick in build order: (the controller's attribute, its class); each
#: piece's ``kernel`` (its own module's arithmetic of ``add`` / ``write``) compiled here
PIECES = (("reference", SinusoidReference), ("frame_task", FrameTask),
          ("posture_task", PostureTask), ("force_task", ContactForceTask),
          ("min_jerk_task", MinJerkTask), ("regularization", Regularization),
          ("eom", EquationOfMotion), ("rigid_contact", RigidContact),
          ("position_limit", JointPositionLimit), ("velocity_limit", JointVelocityLimit),
          ("obstacle", ObstacleAvoidance), ("force_bound", ContactForceBound),
          ("coupled_bound", CoupledForceBound))
_reference, _frame_task, _posture_task, _force_task, _min_jerk_task, _regularization, _eom, \
    _rigid_contact, _position_limit, _velocity_limit, _obstacle, _force_bound, \
    _coupled_bound = (_jit(cls.kernel) for _, cls in PIECES)
# lay: the build's own entries (CompiledBuild.__init__)
DAQP, ROTATION_ERROR, TASK_FRAME = range(3)
# lay[DAQP]: what build_qp does for the solver after the rows
NO_SOLVER, DAQP_PREPARE, DAQP_SOLVE = 0, 1, 2
FN = compiled_daqp.FN       # (native[FN]: DAQP's C function, 0 when unbound)


@_jit
def build_qp(a, t, has_prev, has_last):
    """The QP of eq. 10 for this tick into the problem's buffers (``a``: a :class:`BuildArgs`;
    P, q as ``a.P``, ``a.f``; A, l, u): the cost zeroed, then every piece's kernel in the order
    of :data:`PIECES` on its numbers (``a.ws[a.offsets[i]:a.offsets[i + 1]]``) from its first
    row (``a.rows[i]``); then for DAQP (lay[DAQP]) its inputs (:func:`daqp_prepare`) and, with
    DAQP_SOLVE, the solve (:func:`daqp_solve`) of the rows that can bind (:func:`daqp_compact`).
    The orientation error ``a.e_rot`` = log3(R_ref R_f^T) is given, or written here by
    Pinocchio's log3 when lay[ROTATION_ERROR] holds the address of native_update's C function.
    Returns (data finite, solved: optimal with a finite x, DAQP's exit flag, iterations, DAQP's
    time [s]); flag 0 (no DAQP exit flag is 0): not solved here."""
    lay, ws, o, r = a.lay, a.ws, a.offsets, a.rows
    a.clock[0] = t
    a.flags[1] = has_prev
    a.P[:, :] = 0.0
    a.f[:] = 0.0
    _reference(a, ws[o[0]:o[1]], r[0])
    if lay[ROTATION_ERROR] != 0:
        call_c(lay[ROTATION_ERROR], (a.R_ref.ctypes.data, a.Rf[lay[TASK_FRAME]].ctypes.data,
                                     a.e_rot.ctypes.data))
    _frame_task(a, ws[o[1]:o[2]], r[1])
    _posture_task(a, ws[o[2]:o[3]], r[2])
    _force_task(a, ws[o[3]:o[4]], r[3])
    _min_jerk_task(a, ws[o[4]:o[5]], r[4])
    _regularization(a, ws[o[5]:o[6]], r[5])
    # the constraints' rows (torque limits: constant, written at the first tick)
    _eom(a, ws[o[6]:o[7]], r[6])
    _rigid_contact(a, ws[o[7]:o[8]], r[7])
    _position_limit(a, ws[o[8]:o[9]], r[8])
    _velocity_limit(a, ws[o[9]:o[10]], r[9])
    _obstacle(a, ws[o[10]:o[11]], r[10])
    _force_bound(a, ws[o[11]:o[12]], r[11])
    _coupled_bound(a, ws[o[12]:o[13]], r[12])
    if lay[DAQP] == NO_SOLVER:
        return True, False, 0, 0, 0.0
    if not daqp_prepare(a.flat, a.lu, a.lu_clip, a.sense, a.base, a.last, has_last):
        return False, False, 0, 0, 0.0
    if lay[DAQP] == DAQP_SOLVE and a.native[FN] != 0:     # (never a call of address 0)
        daqp_compact(a.A, a.lu_clip, a.sense, a.A_c, a.lu_c, a.sense_c, a.rows_c, a.problem)
        return daqp_solve(a.native, a.words, a.problem, a.base, has_last, a.x, a.lam, a.last,
                          a.sense_c, a.lam_c, a.rows_c)
    return True, False, 0, 0, 0.0


@structref.register
class BuildArgsType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class BuildArgs(structref.StructRefProxy):
    """The tick's arrays in one object, :func:`build_qp`'s and every piece kernel's one argument
    (numba's dispatch costs ≈ 0.08 µs per array argument): the build's own (lay, the pieces'
    numbers ``ws`` with their ``offsets`` and first ``rows``, ``flags`` = [in contact, has
    q̈_prev], ``clock`` = [t], the reference ``ref`` and ``R_ref``, the frame task's ``W``,
    ``e_rot``, ``err`` and scratch ``WE``, ``cmd``, the force limits per bound id), the state's
    (q, q̇, M, h, per frame J, v, J̇q̇, position, rotation; the obstacle table ``obs`` and
    ``present``, the pair quantities; ``dmin``, ``dsig`` out), the problem's (P, f = q, A, l,
    u; ``flat``, ``lu``) and DAQP's buffers."""


FIELDS = ("lay", "ws", "offsets", "rows", "flags", "clock", "q", "qd", "M", "h", "Jf", "Vf", "Af",
          "Rpos", "Rf", "R_ref", "W", "e_rot", "qdd_prev", "ref", "err", "WE", "cmd", "obs",
          "present", "dist", "normal", "jac", "vel", "bias", "active", "dmin", "dsig", "limits",
          "coupled_limits", "P", "f", "A", "l", "u", "flat", "lu", "lu_clip", "sense", "base",
          "last", "native", "words", "problem", "x", "lam", "A_c", "lu_c", "sense_c", "lam_c",
          "rows_c")
structref.define_proxy(BuildArgs, BuildArgsType, list(FIELDS))
