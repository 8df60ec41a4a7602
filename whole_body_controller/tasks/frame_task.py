"""Frame tracking: end-effector position and orientation with PD + feed-forward (paper §II.A).

Position (paper §II.A):  T(χ) = J_v q̈ + J̇_v q̇ - ẍ^cmd,
    ẍ^cmd = ẍ^ref + K_p (x^ref - x) + K_d (ẋ^ref - ẋ)
(the paper writes K_p (x - x^ref) with its sign inside the gain; here K_p, K_d ≥ 0).
Orientation, same form on the angular part:  T = J_ω q̈ + J̇_ω q̇ - ω̇^cmd,
    ω̇^cmd = ω̇^ref + K_p,R log3(R^ref R^T) + K_d,R (ω^ref - ω)
with the orientation error expressed in the world frame (LOCAL_WORLD_ALIGNED Jacobians).
The cost is ‖T‖²_Q with Q = diag of per-axis weights; in force mode the position weight is
w (I - n n^T) so only the tangential position is held along the contact surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..qp import QPProblem, QPStructure
from .base import Task, add_least_squares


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

    def __init__(self, var, frame: str, kp_pos: float, kd_pos: float, kp_rot: float, kd_rot: float,
                 weight_pos: float = 1.0, weight_rot: float = 1.0):
        super().__init__(var)
        self.frame = frame
        self.kp_pos, self.kd_pos, self.kp_rot, self.kd_rot = kp_pos, kd_pos, kp_rot, kd_rot
        self.weight_pos, self.weight_rot = weight_pos, weight_rot
        self.position_weight = np.eye(3)  # set by the controller per tick (force mode: projector)
        self.last_error = np.zeros(6)     # [x^ref - x; log3(R^ref R^T)]

    def declare(self, structure: QPStructure) -> None:
        structure.add_cost_pattern(self.var.qdd)

    def command(self, fs, ref: FrameReference) -> np.ndarray:
        """(ẍ^cmd; ω̇^cmd) of §II.A."""
        e_p = ref.position - fs.position
        e_r = pin.log3(ref.rotation @ fs.rotation.T)
        self.last_error = np.concatenate([e_p, e_r])
        acc = ref.acceleration + self.kp_pos * e_p + self.kd_pos * (ref.velocity - fs.velocity[:3])
        alpha = (ref.angular_acceleration + self.kp_rot * e_r
                 + self.kd_rot * (ref.angular_velocity - fs.velocity[3:]))
        return np.concatenate([acc, alpha])

    def add(self, state, ctx, pb: QPProblem) -> None:
        fs = state.frames[self.frame]
        cmd = self.command(fs, ctx.frame_reference)
        J, bias = fs.jacobian, fs.bias_acceleration
        W = np.zeros((6, 6))
        W[:3, :3] = self.weight_pos * self.position_weight
        W[3:, 3:] = self.weight_rot * np.eye(3)
        add_least_squares(pb, self.var.qdd, J, cmd - bias, W)
