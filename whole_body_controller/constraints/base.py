"""What every constraint of the QP does: own a fixed slice of rows l ≤ A χ ≤ u and fill it.

At set-up :meth:`declare` reserves the rows and the columns they may touch (fixed sparsity, see
``qp.QPStructure``); every tick :meth:`write` writes the values into that slice in place.
An inactive row is written l = -inf, u = +inf (it stays in the structure).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..qp import QPProblem, QPStructure, RowBlock, Variables


class Constraint(ABC):
    name: str = "constraint"
    relaxable: bool = True

    def __init__(self, var: Variables):
        self.var = var
        self.block: RowBlock | None = None

    def _pattern(self, nrows: int) -> np.ndarray:
        return np.zeros((nrows, self.var.n), dtype=bool)

    @abstractmethod
    def declare(self, structure: QPStructure) -> RowBlock:
        """Reserve this constraint's rows."""

    @abstractmethod
    def write(self, state, ctx, pb: QPProblem) -> None:
        """Write this tick's values into the reserved rows."""
