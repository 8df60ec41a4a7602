"""What a task or a constraint of the QP hands the compiled tick (:mod:`.compiled_build`)."""

from __future__ import annotations

import numpy as np


class Piece:
    """A task or a constraint. Its compiled form: :attr:`kernel`, a plain function
    ``kernel(tick, numbers, row)`` in numba's subset, in the piece's own module beside the
    ``add`` / ``write`` it mirrors (the same arithmetic in the same order of operations), called
    every tick on ``tick`` (compiled.BuildArgs: the state's arrays, the problem's P, q as ``P``,
    ``f`` and A, l, u), the piece's :meth:`numbers` and its first row (a constraint's block; 0
    for a task); the constants stay as the pieces wrote them at the first tick. None: nothing
    changes per tick. A piece whose numbers depend on more than its config (a target set at the
    first tick) also defines ``numbers_key(state)``: a tuple of objects, the numbers packed again
    each tick one of them is another object."""

    kernel = None

    def numbers(self, state) -> np.ndarray:
        """The live values :attr:`kernel` reads, in its order (packed again after every
        ``configure``); the same length every time."""
        return np.zeros(0)
