"""Frame tracking: end-effector position and orientation with PD + feed-forward (paper §II.A).

Position (paper §II.A):  T(χ) = J_v q̈ + J̇_v q̇ - ẍ^cmd,
    ẍ^cmd = ẍ^ref + K_p sat(x^ref - x) + K_d (ẋ^ref - ẋ),   sat(e) = e · min(1, e_max / ‖e‖)
(the paper writes K_p (x - x^ref) with its sign inside the gain; here K_p, K_d ≥ 0). The
saturation (``max_position_error`` e_max; 0 = none; not in the paper) is the classic operational-
space error clamp: while an obstacle blocks the task the error grows (8 cm in E2), and without
it the task comes back at K_p ‖e‖ ≈ 32 m/s² the instant the obstacle lets go, runs the arm into
its joint velocity limits and makes the largest torque rate of the run (README, "Results").
sat is continuous, so it adds no jump of its own.
Orientation, same form on the angular part:  T = J_ω q̈ + J̇_ω q̇ - ω̇^cmd,
    ω̇^cmd = ω̇^ref + K_p,R log3(R^ref R^T) + K_d,R (ω^ref - ω)
with the orientation error expressed in the world frame (LOCAL_WORLD_ALIGNED Jacobians).
The cost is ‖T‖²_Q with Q = diag of per-axis weights; in force mode the position weight is
w (I - n n^T) so only the tangential position is held along the contact surface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from smooth_constraint_control.qp_support import fixed_order as fo
from ..qp import QPProblem, QPStructure
from .base import Task


@dataclass
class FrameReference:
    """Reference of a frame at one instant (world frame)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    rotation: np.ndarray
    angular_velocity: np.ndarray
    angular_acceleration: np.ndarray


class FrameTask(Task):
    name = "frame_task"

    def __init__(self, var, frame: str):
        super().__init__(var)
        self.frame = frame
        self.kp_pos = self.kd_pos = self.kp_rot = self.kd_rot = 0.0
        self.weight_pos = self.weight_rot = 1.0
        self.max_error = 0.0              # e_max of sat(e) [m], 0 = none
        self.position_weight = np.eye(3)  # set by the controller per tick (force mode: projector)
        self.last_error = np.zeros(6)     # [x^ref - x; log3(R^ref R^T)]
        self._gains_key = None
        self._W_key = None

    def configure(self, cfg) -> None:
        self.kp_pos, self.kd_pos = cfg.kp_position, cfg.kd_position
        self.kp_rot, self.kd_rot = cfg.kp_orientation, cfg.kd_orientation
        self.weight_pos, self.weight_rot = cfg.weight_position, cfg.weight_orientation
        self.max_error = cfg.max_position_error

    def declare(self, structure: QPStructure) -> None:
        structure.add_cost_pattern(self.var.qdd)

    def command(self, fs, ref: FrameReference) -> np.ndarray:
        """(ẍ^cmd; ω̇^cmd) of §II.A, as one 6-vector: ref_acc + K_p sat(e) + K_d (ref_vel - v);
        ``last_error`` keeps the unsaturated e."""
        e = np.empty(6)
        np.subtract(ref.position, fs.position, out=e[:3])
        e[3:] = pin.log3(fo.matmul(ref.rotation, fs.rotation.T))
        self.last_error = e
        gains = (self.kp_pos, self.kd_pos, self.kp_rot, self.kd_rot)
        if gains != self._gains_key:
            self._gains_key = gains
            self._kp6 = np.repeat([self.kp_pos, self.kp_rot], 3)
            self._kd6 = np.repeat([self.kd_pos, self.kd_rot], 3)
        ref_vel = np.concatenate((ref.velocity, ref.angular_velocity))
        ref_vel -= fs.velocity
        ref_vel *= self._kd6
        cmd = np.concatenate((ref.acceleration, ref.angular_acceleration))
        cmd += self._kp6 * e
        if self.max_error > 0.0:
            n = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
            if n > self.max_error:
                cmd[:3] -= self.kp_pos * (1.0 - self.max_error / n) * e[:3]
        cmd += ref_vel
        return cmd

    def weight_matrix(self) -> np.ndarray:
        """Q = diag(w_pos · position_weight, w_rot I) (eq. 10), rebuilt only when it changes."""
        key = self._W_key
        pw = self.position_weight
        if key is None or key[0] is not pw or key[1] != self.weight_pos or key[2] != self.weight_rot:
            W = np.zeros((6, 6))
            W[:3, :3] = self.weight_pos * pw
            W[3:, 3:] = self.weight_rot * np.eye(3)
            self._W, self._W_key = W, (pw, self.weight_pos, self.weight_rot)
        return self._W

    def _bind(self, pb: QPProblem) -> None:
        self._P_qdd = pb.P[self.var.qdd, self.var.qdd]
        self._q_qdd = pb.q[self.var.qdd]

    def add(self, state, ctx, pb: QPProblem) -> None:
        self._views(pb)
        fs = state.frames[self.frame]
        cmd = self.command(fs, ctx.frame_reference)
        cmd -= fs.bias_acceleration              # f = ẍ^cmd - J̇q̇:  T = J q̈ - f
        J = fs.jacobian
        WE = fo.matmul(self.weight_matrix(), J)
        self._P_qdd += fo.matmul(J.T, WE)        # P += J^T Q J
        self._q_qdd -= fo.matmul(WE.T, cmd)      # q -= J^T Q f

    def numbers(self, state) -> np.ndarray:
        """[K_p, K_d, K_p,R, K_d,R, e_max, the frame's index in the state, the q̈ columns' start]
        (Q is the tick's ``W``: :meth:`weight_matrix`)."""
        return np.array([self.kp_pos, self.kd_pos, self.kp_rot, self.kd_rot, self.max_error,
                         state.frame_names.index(self.frame), self.var.qdd.start], float)

    @staticmethod
    def kernel(a, par, row):
        """:meth:`add`: ẍ^cmd = ẍ^ref + K_p sat(e) + K_d (ẋ^ref - ẋ) - J̇q̇ (ω̇ alike),
        P += J^T Q J, q -= (Q J)^T ẍ^cmd, from the reference ``a.ref`` (rows: position,
        velocity, acceleration) and the orientation error ``a.e_rot``; ``a.err`` = e unsaturated."""
        P, f, W, e_rot, ref, err, WE, cmd = a.P, a.f, a.W, a.e_rot, a.ref, a.err, a.WE, a.cmd
        tf, c0 = int(par[5]), int(par[6])
        J, v, acc, pos = a.Jf[tf], a.Vf[tf], a.Af[tf], a.Rpos[tf]
        nv = J.shape[1]
        for i in range(3):
            err[i] = ref[0, i] - pos[i]
            err[3 + i] = e_rot[i]
        kp_pos, kd_pos, kp_rot, kd_rot, emax = par[0], par[1], par[2], par[3], par[4]
        for i in range(6):
            cmd[i] = (ref[2, i] if i < 3 else 0.0) + (kp_pos if i < 3 else kp_rot) * err[i]
        if emax > 0.0:
            n = math.sqrt(err[0] * err[0] + err[1] * err[1] + err[2] * err[2])
            if n > emax:
                s = kp_pos * (1.0 - emax / n)
                for i in range(3):
                    cmd[i] -= s * err[i]
        for i in range(6):
            cmd[i] += ((ref[1, i] if i < 3 else 0.0) - v[i]) * (kd_pos if i < 3 else kd_rot)
            cmd[i] -= acc[i]
        for i in range(6):
            for j in range(nv):
                s = 0.0
                for k in range(6):
                    s += W[i, k] * J[k, j]
                WE[i, j] = s
        for r in range(nv):
            for c in range(nv):
                s = 0.0
                for i in range(6):
                    s += J[i, r] * WE[i, c]
                P[c0 + r, c0 + c] += s
            s = 0.0
            for i in range(6):
                s += WE[i, r] * cmd[i]
            f[c0 + r] -= s
