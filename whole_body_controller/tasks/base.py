"""What every task of the QP (eq. 10) does: add a weighted least-squares term to the cost.

A task T(χ) = E χ - f weighted by W (the paper's ‖T(χ)‖²_Q) contributes, in OSQP's ½χ^T P χ + q^T χ
convention, P += E^T W E and q += -E^T W f (the constant is dropped; the factor ½ scales the
whole objective and does not change the minimiser). Each task declares once which Hessian entries
it writes (:meth:`declare`) so the QP sparsity is fixed, then writes values every tick (:meth:`add`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..piece import Piece
from ..qp import QPProblem, QPStructure, Variables


class Task(Piece, ABC):
    """One cost term; subclasses cite the paper's equation in :meth:`add`."""

    name: str = "task"

    def __init__(self, var: Variables):
        self.var = var
        self._pb = None

    def _views(self, pb: QPProblem) -> tuple[np.ndarray, np.ndarray]:
        """(diagonal of P, q) as writable views, cached for the problem object (adding w to the
        diagonal is P += w I: the off-diagonal entries are unchanged)."""
        if pb is not self._pb:
            self._pb = pb
            n = pb.P.shape[0]
            self._P_diag = pb.P.reshape(-1)[::n + 1]
            if not np.shares_memory(self._P_diag, pb.P):  # P not contiguous: no view possible
                self._pb = None
                raise ValueError("QPProblem.P must be C-contiguous")
            self._bind(pb)
        return self._P_diag, pb.q

    def _bind(self, pb: QPProblem) -> None:
        """Take the views a subclass writes (called once per problem object)."""

    def configure(self, cfg) -> None:
        """Take this task's live values (gains, weights) from the controller config."""

    @abstractmethod
    def declare(self, structure: QPStructure) -> None:
        """Reserve the Hessian pattern this task writes."""

    @abstractmethod
    def add(self, state, ctx, pb: QPProblem) -> None:
        """Add this tick's term to pb.P and pb.q."""

