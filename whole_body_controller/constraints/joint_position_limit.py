"""Joint position limits (eq. 5) with the constraint time step δt_c > dt (§III.C).

    q_min + m ≤ q_k + q̇_k δt_c + q̈_k δt_c²/2 ≤ q_max - m

Discretising with δt_c larger than the control step removes the truncation-error chattering of
§III.C; but on the distance D to a limit the active row then acts as the damped spring
D̈ = -(2/δt_c)Ḋ - (2/δt_c²)D (ζ = 1/√2), which overshoots the line it guards: about e^{-π} ≈ 4 % of
|q̇| δt_c for a joint coasting into it, more when the task keeps pushing (measured: 0.021 rad
with δt_c = 0.1 s in the 5 s unreachable-target test). The margin m ≥ 0 (``joint_limit_margin``,
default 0.04 rad) covers that overshoot so the URDF limits themselves hold.
Relaxable (fallback 1).
"""

from __future__ import annotations

import numpy as np

from smooth_constraint_control.contract.errors import ConfigError

from ..qp import QPProblem
from .base import JointRows


def margin_problem(joint_names, q_min, q_max, margin: float) -> str:
    """Why ``margin`` inside each joint's limits leaves some joint no range ("" if it does not)."""
    narrow = [f"{j} [{lo:g}, {hi:g}]" for j, lo, hi in zip(joint_names, q_min, q_max)
              if lo + margin >= hi - margin]
    if not narrow:
        return ""
    return (f"joint_limit_margin = {margin:g} leaves no range inside the limits of "
            f"{', '.join(narrow)}: lock the joint (robot.locked_joints, parameter locked_joints) "
            "or lower joint_limit_margin")


class JointPositionLimit(JointRows):
    name = "joint_position_limit"

    def __init__(self, var, q_min, q_max, margin: float, joint_names: list[str]):
        super().__init__(var, joint_names)
        self.q_min = np.asarray(q_min, float) + margin
        self.q_max = np.asarray(q_max, float) - margin
        problem = margin_problem(joint_names, q_min, q_max, margin)
        if problem:
            raise ConfigError(problem)
        self.dt_c = 0.0

    def configure(self, cfg) -> None:
        self.dt_c = cfg.joint_limit_dt

    def write(self, state, ctx, pb: QPProblem) -> None:
        A, l, u = self._views(pb)
        dt = self.dt_c
        # the row divided by δt_c²/2 (same constraint; rows of unit scale help OSQP converge)
        if self._constant_pending():
            self._write_unit_rows(A)
        pred = state.qd * dt
        pred += state.q                      # q + q̇ δt_c
        k = 2.0 / (dt * dt)
        np.subtract(self.q_min, pred, out=l)
        l *= k
        np.subtract(self.q_max, pred, out=u)
        u *= k

    def numbers(self, state) -> np.ndarray:
        """[δt_c, q_min + m (nv), q_max - m (nv)]."""
        return np.concatenate([[self.dt_c], self.q_min, self.q_max])

    @staticmethod
    def kernel(a, par, row):
        """:meth:`write`: (q_lim - q - q̇ δt_c) 2/δt_c² on both sides."""
        l, u, q, qd = a.l, a.u, a.q, a.qd
        nv = q.shape[0]
        dt = par[0]
        kk = 2.0 / (dt * dt)
        for j in range(nv):
            pred = qd[j] * dt + q[j]
            l[row + j] = (par[1 + j] - pred) * kk
            u[row + j] = (par[1 + nv + j] - pred) * kk
