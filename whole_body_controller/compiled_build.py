"""The compiled QP build of a tick: the pieces' numbers stacked for
:func:`whole_body_controller.compiled.build_qp`, which then writes what the tasks and constraints
write every tick (eq. 2, 4-6, 8-10, 12) in one call, each piece by its own kernel.

A piece hands over what its kernel reads (``numbers(state)``: its gains, limits, δt_c, the
indices of its frames, ...; the layout is the piece's, beside its kernel) and, for a constraint,
its block's first row; the build reads nothing else of it. The constant entries (unit coefficients, the contact basis rows, infinite bounds) and the values
fixed at the first tick (the posture target, the reference's centre and orientation) come from
the pieces themselves: the first tick of a controller is built by the pieces (the reference),
and :meth:`CompiledBuild.prepare` then takes over. Live values are re-packed by
:meth:`CompiledBuild.configure` (the controller's ``reconfigure``). Used only when numba is
installed (:func:`load_kernels`); test/test_controller_compiled.py checks the torques of both
paths on the closed loop.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from smooth_constraint_control.qp_support import fixed_order as fo

from . import native_update
from .bound_inputs import ObstacleState
from .daqp_solver import unbound_native


def load_kernels():
    """The module of compiled kernels, or None when numba is not installed."""
    try:
        from . import compiled  # lazy: numba is optional; without it every tick takes the reference path
    except ImportError:
        return None
    return compiled


_WARM_UP: list[bool] = []   # the result of this process's warm-up, once


def warm_up(controller_class, robot, cfg) -> bool:
    """Compile the kernels (or load them from numba's cache: ≈ 7 s the first time in a fresh
    clone, ≈ 0.5 s after) before the first real tick, by two ticks of a throwaway controller
    (``controller_class``) at the neutral configuration with one far obstacle (every kernel): a
    node pays it at start-up, not in its first answer. False if those ticks did not run the
    compiled path cleanly."""
    if _WARM_UP:
        return _WARM_UP[0]
    _WARM_UP.append(True)
    nv, far = robot.nv, np.full(3, 1e3)
    cfg = cfg.replace(obstacle_ids=("warm_up",), obstacle_radii=(0.05,))
    # a writable centre, and a read-only one (the runtime's: rows of SmoothedObstacles.at's
    # arrays, copied into the RobotState's obstacle table): no kernel left to compile in a tick
    fixed = far.copy()
    fixed.setflags(write=False)
    ctrl = controller_class(robot, cfg, compiled=True)
    q = pin.neutral(robot.model)
    ok = ctrl.compiled is not None
    for k, centre in enumerate((far, fixed)):
        obstacles = {"warm_up": ObstacleState(centre, np.zeros(3), np.zeros(3), 0.05, 0.0)}
        res = ctrl.tick(k * cfg.dt, q, np.zeros(nv), obstacles, {})
        ok = ok and res.fallback == "none"
    _WARM_UP[0] = ok
    return ok


class CompiledBuild:
    """Buffers and packed values of ``compiled.build_qp`` for one controller: each piece of
    ``compiled.PIECES`` hands over its numbers (``numbers``) and, for a constraint, its first
    row; the build stacks them, binds the tick's arrays once (``compiled.BuildArgs``) and calls
    the kernel each tick."""

    @classmethod
    def create(cls, ctrl, kernels, native: bool = False):
        """The compiled build of ``ctrl``, or None (no kernels, or a state the kernels do not
        cover: obstacles on a robot with meshes); ``native``: the orientation error by the
        extension's log3 (:mod:`.native_update`; the caller's state runs the native update, so
        the extension is built)."""
        if kernels is None or not cls.supports(ctrl):
            return None
        return cls(ctrl, kernels, native)

    def __init__(self, ctrl, kernels, native: bool = False):
        self.k = k = kernels
        self.ctrl = ctrl
        var, st, cfg = ctrl.var, ctrl.state, ctrl.config
        self.pieces = [getattr(ctrl, name) for name, _cls in k.PIECES]
        sizes = [len(p.numbers(st)) for p in self.pieces]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        self.rows = np.array([p.block.rows.start if getattr(p, "block", None) else 0
                              for p in self.pieces], np.int64)
        self.ws = np.zeros(int(self.offsets[-1]))
        self._numbers = [self.ws[a:b] for a, b in zip(self.offsets[:-1], self.offsets[1:])]
        # the pieces whose numbers depend on more than the config (the posture target and the
        # reference's centre, set at the first tick): packed again when their key changes
        self._keyed = [(i, p) for i, p in enumerate(self.pieces) if hasattr(p, "numbers_key")]
        self._keys: dict[int, tuple] = {}
        self.lay = lay = np.zeros(3, np.int64)
        lay[k.TASK_FRAME] = st.frame_names.index(cfg.task_frame)
        self.flags = np.zeros(2, np.int64)          # [in contact, has q̈_prev]
        self.clock = np.zeros(1)
        self.force_ids = list(ctrl.force_bound.bound_ids)
        self.coupled_ids = list(ctrl.coupled_bound.bound_ids)
        self.limits, self.coupled_limits = np.zeros(len(self.force_ids)), \
            np.zeros(len(self.coupled_ids))
        K, P = len(st.obstacle_ids), len(st.pair_names)
        self.dmin, self.dsig = np.zeros(K), np.zeros((K, P))
        self.ref, self.rotation_ref = np.zeros((3, 3)), np.zeros((3, 3))
        self.err, self.e_rot, self.cmd = np.zeros(6), np.zeros(3), np.zeros(6)
        self.WE = np.zeros((6, var.nv))
        self._mode = None          # the contact mode whose constants the pieces wrote
        # the orientation error by Pinocchio's C++ log3 inside the kernel (native_update), else
        # by pin.log3 here
        lay[k.ROTATION_ERROR] = native_update.rotation_error_address() if native else 0
        self.qdd_prev = np.zeros(var.nv)   # the last tick's q̈ (zeros before the first)
        self._args = {}                    # ids of the key -> (key, lay[DAQP], BuildArgs)
        # DAQP's inputs prepared by the same kernel call, and the solve too where DAQP's C
        # function is bound to the controller's problem (DaqpSolver.bind, .prepared)
        self.solver = ctrl.solver if getattr(ctrl.solver, "kernels", None) is not None else None
        lay[k.DAQP] = k.NO_SOLVER
        if self.solver is not None:
            self.solver.bind(ctrl.problem)
        none_i = np.zeros(0, np.intc)
        self._no_solver = (np.zeros((2, 0)), none_i, none_i, none_i, False, False,
                           *unbound_native(var.n))

    @staticmethod
    def supports(ctrl) -> bool:
        """The compiled state (primitives only) is there for every obstacle."""
        return not ctrl.state.obstacle_ids or ctrl.state.kernels is not None

    def configure(self) -> None:
        """Pack every piece's numbers (after their own ``configure``)."""
        st = self.ctrl.state
        for view, piece in zip(self._numbers, self.pieces):
            view[:] = piece.numbers(st)
        self._keys.clear()

    def ready(self, in_contact: bool) -> bool:
        return self._mode == in_contact

    def prepare(self, in_contact: bool) -> None:
        """After a tick built by the pieces: their constants are in place for this mode."""
        self._mode = bool(in_contact)
        self.flags[0] = self._mode
        self.configure()

    def _pack_keyed(self) -> None:
        """The numbers of the pieces whose key changed (first tick, or a live change)."""
        st, keys = self.ctrl.state, self._keys
        for i, piece in self._keyed:
            key = piece.numbers_key(st)
            held = keys.get(i)
            if held is None or any(a is not b for a, b in zip(key, held)):
                self._numbers[i][:] = piece.numbers(st)
                keys[i] = key

    def _bound_args(self, pb):
        """The kernel's arrays for ``pb`` in one ``compiled.BuildArgs``, made again only when one
        of them is another array (the frame task's weights after a live change, another
        problem, DAQP's C call bound or unbound): every other buffer is written in place."""
        c, st, s, k = self.ctrl, self.ctrl.state, self.solver, self.k
        W = c.frame_task.weight_matrix()
        key = (pb, W, s.native if s is not None else None)   # (DAQP's C call bound or not)
        ids = tuple(map(id, key))
        held = self._args.get(ids)
        if held is not None:
            self.lay[k.DAQP] = held[1]          # what the kernel does for DAQP with these arrays
            return held[2]
        if s is not None:
            lu_clip, sense, base, last, _, solve, *native = s.prepare_buffers(pb)
            mode = k.DAQP_SOLVE if solve else k.DAQP_PREPARE
        else:
            lu_clip, sense, base, last, _, solve, *native = self._no_solver
            mode = k.NO_SOLVER
        self.lay[k.DAQP] = mode
        nx, m = pb.q.shape[0], pb.A.shape[0]
        flat, lu = pb._flat, pb._lu
        P, A = flat[:nx * nx].reshape(nx, nx), flat[nx * nx + nx:].reshape(m, nx)
        args = k.BuildArgs(
            self.lay, self.ws, self.offsets, self.rows, self.flags, self.clock, st.q_now,
            st.qd_now, st.M, st.h, st.frame_jacobian, st.frame_velocity, st.frame_bias,
            st.frame_position, st.frame_rotation, self.rotation_ref, W, self.e_rot, self.qdd_prev,
            self.ref, self.err, self.WE, self.cmd, st.obstacle_table, st.obstacle_present,
            st.pair_distance, st.pair_normal, st.pair_jacobian, st.pair_velocity, st.pair_bias,
            st.pair_active, self.dmin, self.dsig, self.limits, self.coupled_limits, P,
            flat[nx * nx:nx * nx + nx], A, lu[0], lu[1], flat, lu, lu_clip, sense, base, last,
            *native)
        if len(self._args) >= 4:
            self._args.clear()
        self._args[ids] = (key, mode, args)  # (the key's objects held: their ids stay theirs)
        return args

    def build(self, t: float, batch, force_limits: dict, qdd_prev, pb):
        """Write this tick's QP into ``pb`` for the obstacles of ``batch`` (an ObstacleBatch:
        the state's table, which the kernel reads in place); returns ({obstacle id: min d},
        task error e)."""
        c, st = self.ctrl, self.ctrl.state
        self._pack_keyed()
        if self._mode:
            for values, ids in ((self.limits, self.force_ids),
                                (self.coupled_limits, self.coupled_ids)):
                for i, bid in enumerate(ids):
                    values[i] = force_limits.get(bid, 0.0)
        if not self.lay[self.k.ROTATION_ERROR]:     # (else the kernel writes it: C++ log3)
            fs = st.frames[c.config.task_frame]
            self.e_rot[:] = pin.log3(fo.matmul(c.reference.rotation, fs.rotation.T))
        has_prev = qdd_prev is not None
        if has_prev:
            self.qdd_prev[:] = qdd_prev
        s, k = self.solver, self.k
        has_last = s is not None and s.has_last()
        ok, solved, flag, iters, seconds = k.build_qp(self._bound_args(pb), t, has_prev, has_last)
        if s is not None:
            s.prepared(pb, ok, solved, flag, iters, seconds)
        c.frame_task.last_error = self.err
        rows = batch.rows
        last_d = c.obstacle.last_distance
        last_d.clear()
        last_d.update(zip(batch.ids, self.dsig[rows]))
        return dict(zip(batch.ids, self.dmin[rows].tolist())), self.err
