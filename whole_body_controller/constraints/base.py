"""What every constraint of the QP does: own a fixed slice of rows l ≤ A χ ≤ u and fill it.

At set-up :meth:`declare` reserves the rows and the columns they may touch (fixed sparsity, see
``qp.QPStructure``); every tick :meth:`write` writes the values into that slice in place.
An inactive row is written l = -inf, u = +inf (it stays in the structure).

Per-tick cost: the views of the block (and of its column slices) are taken once per problem
object (:meth:`Constraint._views`), and the values that do not depend on the state (unit
coefficients, constant bounds) are written once per problem and contact mode
(:meth:`Constraint._constant_pending`); :meth:`write` then only writes what changes.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..piece import Piece
from ..qp import QPProblem, QPStructure, RowBlock, Variables


class Constraint(Piece, ABC):
    name: str = "constraint"
    relaxable: bool = True

    def __init__(self, var: Variables):
        self.var = var
        self.block: RowBlock | None = None
        self._pb = None
        self._const_key = None

    def _views(self, pb: QPProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A rows, l, u) views of the block, cached for the problem object."""
        if pb is not self._pb:
            self._pb = pb
            self._A, self._l, self._u = pb.block(self.block)
            self._const_key = None
            self._bind(self._A)
        return self._A, self._l, self._u

    def _bind(self, A: np.ndarray) -> None:
        """Take the column views a subclass writes (called once per problem object)."""

    def _constant_pending(self, key=True) -> bool:
        """True once per problem object and ``key`` (e.g. the contact mode): write the constants."""
        if self._const_key == key:
            return False
        self._const_key = key
        return True

    def _pattern(self, nrows: int) -> np.ndarray:
        return np.zeros((nrows, self.var.n), dtype=bool)

    def _declare(self, structure: QPStructure, pattern: np.ndarray, labels) -> RowBlock:
        """Reserve the rows of ``pattern``, named ``<name>[label]`` (one label per row)."""
        self.block = structure.add_rows(self.name, pattern, self.relaxable,
                                        [f"{self.name}[{x}]" for x in labels])
        return self.block

    def configure(self, cfg) -> None:
        """Take this constraint's live values (δt_c, d_safe) from the controller config."""

    @abstractmethod
    def declare(self, structure: QPStructure) -> RowBlock:
        """Reserve this constraint's rows."""

    @abstractmethod
    def write(self, state, ctx, pb: QPProblem) -> None:
        """Write this tick's values into the reserved rows."""


class JointRows(Constraint):
    """One row per joint on one block of χ (``column``: ``"qdd"`` or ``"tau"``), coefficient 1
    (eq. 4-6 divided by their constant factor): the rows of the joint limits."""

    column = "qdd"

    def __init__(self, var: Variables, joint_names):
        super().__init__(var)
        self._eye = np.eye(var.nv)
        self.joint_names = list(joint_names)

    def declare(self, structure: QPStructure) -> RowBlock:
        nv, cols = self.var.nv, getattr(self.var, self.column)
        pat = self._pattern(nv)
        pat[np.arange(nv), cols.start + np.arange(nv)] = True
        return self._declare(structure, pat, self.joint_names)

    def _write_unit_rows(self, A: np.ndarray) -> None:
        A[:, getattr(self.var, self.column)] = self._eye
