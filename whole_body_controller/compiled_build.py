"""The compiled QP build of a tick: the pieces' values packed once for
:func:`whole_body_controller.compiled.build_qp`, which then writes what the tasks and constraints
write every tick (eq. 2, 4-6, 8-10, 12) in one call.

The constant entries (unit coefficients, the contact basis rows, infinite bounds) and the values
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
    """Buffers and packed values of ``compiled.build_qp`` for one controller."""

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
        nv, nc, ncb = var.nv, var.n_contacts, len(ctrl.coupled_bound.bound_ids)
        names = st.frame_names
        lay = np.zeros(k.CONTACT_FRAMES + nc, np.int64)
        rows = {c.name: c.block.rows.start for c in ctrl.constraints}
        lay[[k.NV, k.NC, k.NX, k.NROWS, k.NPAIR, k.NOBS, k.NCB]] = (
            nv, nc, var.n, ctrl.structure.m, len(st.pair_names), len(st.obstacle_ids), ncb)
        for key, name in ((k.R_EOM, "equation_of_motion"), (k.R_RIGID, "rigid_contact"),
                          (k.R_POS, "joint_position_limit"), (k.R_VEL, "joint_velocity_limit"),
                          (k.R_OBS, "obstacle_avoidance"), (k.R_FB, "contact_force_bound"),
                          (k.R_CB, "coupled_force_bound")):
            lay[key] = rows[name]
        lay[k.TASK_FRAME] = names.index(cfg.task_frame)
        lay[k.CONTACT_FRAMES:] = [names.index(f) for f in cfg.contact_frames]
        lay[[k.ON0, k.ON1, k.ON2]] = ctrl.rigid_contact.constrained
        K, P = len(st.obstacle_ids), len(st.pair_names)
        # one workspace for the kernel's own arrays (one argument instead of eleven), offsets in lay
        sizes = ((k.W_PAR, k.N_PAR), (k.W_VEC, 5 * nv + var.n + 6), (k.W_NORMALS, 3 * nc),
                 (k.W_BASES, 9 * nc), (k.W_LIMITS, nc + ncb), (k.W_OBS, 11 * K), (k.W_PRESENT, K),
                 (k.W_ERR, 6), (k.W_DMIN, K), (k.W_DSIG, K * P), (k.W_SCR, 15 + 6 * nv))
        offset = 0
        for key, size in sizes:
            lay[key] = offset
            offset += size
        lay[k.W_END] = offset
        self.ws = ws = np.zeros(offset)

        def view(key, nxt, shape=None):
            v = ws[lay[key]:lay[nxt]]
            return v if shape is None else v.reshape(shape)

        self.par, self.vec = view(k.W_PAR, k.W_VEC), view(k.W_VEC, k.W_NORMALS)
        self.normals = view(k.W_NORMALS, k.W_BASES, (nc, 3))
        self.bases = view(k.W_BASES, k.W_LIMITS, (nc, 3, 3))
        self.normals[:] = np.array(ctrl.force_task.normals, float).reshape(nc, 3)
        self.bases[:] = np.array(ctrl.rigid_contact.bases, float).reshape(nc, 3, 3)
        self.limits, self.obs = view(k.W_LIMITS, k.W_OBS), view(k.W_OBS, k.W_PRESENT, (K, 11))
        self.present, self.err = view(k.W_PRESENT, k.W_ERR), view(k.W_ERR, k.W_DMIN)
        self.dmin, self.dsig = view(k.W_DMIN, k.W_DSIG), view(k.W_DSIG, k.W_SCR, (K, P))
        self._bound_ids = list(ctrl.force_bound.bound_ids) + list(ctrl.coupled_bound.bound_ids)
        self._mode = None          # the contact mode whose constants the pieces wrote
        self._packed = None        # (posture target, reference centre, rotation) packed
        # the orientation error by Pinocchio's C++ log3 inside the kernel (native_update), else
        # by pin.log3 here; R_ref: the reference rotation, row-major, packed with the targets
        lay[k.ROTATION_ERROR] = native_update.rotation_error_address() if native else 0
        self.rotation_ref, self.e_rot = np.zeros((3, 3)), np.zeros(3)
        self.qdd_prev = np.zeros(nv)       # the last tick's q̈ (zeros before the first)
        self._args = {}                    # ids of the key -> (key, lay[DAQP], BuildArgs)
        # DAQP's inputs prepared by the same kernel call, and the solve too where DAQP's C
        # function is bound to the controller's problem (DaqpSolver.bind, .prepared)
        self.solver = ctrl.solver if getattr(ctrl.solver, "kernels", None) is not None else None
        lay[k.DAQP] = k.NO_SOLVER
        if self.solver is not None:
            self.solver.bind(ctrl.problem)
        self.lay = lay
        none_i = np.zeros(0, np.intc)
        words = np.zeros(16, np.int32)
        self._no_solver = (np.zeros((2, 0)), none_i, none_i, none_i, False, False,
                           np.zeros(4, np.int64), words, words, np.zeros(0), np.zeros(0),
                           np.zeros((0, var.n)), np.zeros((2, 0)), none_i, np.zeros(0),
                           np.zeros(0, np.int64))

    @staticmethod
    def supports(ctrl) -> bool:
        """The compiled state (primitives only) is there for every obstacle."""
        return not ctrl.state.obstacle_ids or ctrl.state.kernels is not None

    def configure(self) -> None:
        """Pack the pieces' live values (after their own ``configure``)."""
        c, k = self.ctrl, self.k
        ft, pt, ob = c.frame_task, c.posture_task, c.obstacle
        par = self.par
        par[[k.KP_POS, k.KD_POS, k.KP_ROT, k.KD_ROT, k.MAX_ERR]] = (
            ft.kp_pos, ft.kd_pos, ft.kp_rot, ft.kd_rot, ft.max_error)
        par[[k.POST_KP, k.POST_KD, k.POST_W]] = pt.kp, pt.kd, pt.weight
        par[[k.JERK_W, k.FORCE_W, k.F_REF]] = (c.min_jerk_task.weight, c.force_task.weight,
                                               c.force_task.f_ref)
        par[[k.QLIM_DT, k.VLIM_DT, k.OBS_DT, k.D_SAFE]] = (
            c.position_limit.dt_c, c.velocity_limit.dt_c, ob.dt_c, ob.safety_distance)
        par[[k.AMPLITUDE, k.FREQUENCY]] = c.reference.amplitude, c.reference.frequency
        nv = c.var.nv
        v = self.vec
        v[nv:2 * nv], v[2 * nv:3 * nv] = c.position_limit.q_min, c.position_limit.q_max
        v[3 * nv:4 * nv] = c.velocity_limit.qd_max
        v[4 * nv:5 * nv] = -c.velocity_limit.qd_max
        v[5 * nv:5 * nv + c.var.n] = c.regularization._diag
        v[-3:] = c.reference.axis
        self._packed = None

    def ready(self, in_contact: bool) -> bool:
        return self._mode == in_contact

    def prepare(self, in_contact: bool) -> None:
        """After a tick built by the pieces: their constants are in place for this mode."""
        self._mode = bool(in_contact)
        self.lay[self.k.IN_CONTACT] = self._mode
        self.configure()

    def _pack_targets(self) -> None:
        """The posture target and the reference centre, once set (first tick, or a live change)."""
        c = self.ctrl
        pt, ref = c.posture_task, c.reference
        if pt.weight > 0.0 and pt.q_ref is None:
            pt.q_ref = c.state.q.copy()          # as PostureTask.add: the first state it sees
        key = (pt.q_ref, ref.centre, ref.rotation)
        packed = self._packed
        if packed is None or not all(a is b for a, b in zip(key, packed)):
            nv = c.var.nv
            self.vec[:nv] = 0.0 if pt.q_ref is None else pt.q_ref
            self.vec[5 * nv + c.var.n:5 * nv + c.var.n + 3] = ref.centre
            self.rotation_ref[:] = ref.rotation
            self._packed = key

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
        args = k.BuildArgs(
            self.lay, self.ws, st.q_now, st.qd_now, st.M, st.h, st.frame_jacobian,
            st.frame_velocity, st.frame_bias, st.frame_position, st.frame_rotation,
            self.rotation_ref, W, self.e_rot, self.qdd_prev, st.pair_distance, st.pair_normal,
            st.pair_jacobian, st.pair_velocity, st.pair_bias, st.pair_active, pb._flat, pb._lu,
            lu_clip, sense, base, last, *native)
        if len(self._args) >= 4:
            self._args.clear()
        self._args[ids] = (key, mode, args)  # (the key's objects held: their ids stay theirs)
        return args

    def build(self, t: float, batch, force_limits: dict, qdd_prev, pb):
        """Write this tick's QP into ``pb`` for the obstacles of ``batch`` (an ObstacleBatch);
        returns ({obstacle id: min d}, task error e)."""
        c, st = self.ctrl, self.ctrl.state
        self._pack_targets()
        if self._mode:
            lim = self.limits
            for i, bid in enumerate(self._bound_ids):
                lim[i] = force_limits.get(bid, 0.0)
        # the obstacles of the batch (the state's table), all in the state (this path's robots
        # have primitives: RobotState._pairs_compiled holds every obstacle it is given)
        rows = batch.rows
        self.present[:] = batch.present
        self.obs[:] = batch.table
        if not self.lay[self.k.ROTATION_ERROR]:     # (else the kernel writes it: C++ log3)
            fs = st.frames[c.config.task_frame]
            self.e_rot[:] = pin.log3(fo.matmul(c.reference.rotation, fs.rotation.T))
        has_prev = qdd_prev is not None
        if has_prev:
            self.qdd_prev[:] = qdd_prev
        s, k = self.solver, self.k
        has_last = s is not None and s.has_last()
        ok, solved, flag, iters, seconds = k.build_qp_bound(self._bound_args(pb), t, has_prev,
                                                            has_last)
        if s is not None:
            s.prepared(pb, ok, solved, flag, iters, seconds)
        c.frame_task.last_error = self.err
        last_d = c.obstacle.last_distance
        last_d.clear()
        last_d.update(zip(batch.ids, self.dsig[rows]))
        return dict(zip(batch.ids, self.dmin[rows].tolist())), self.err
