"""The obstacles of one tick, as the controller's ``tick`` takes them: one :class:`ObstacleState`
per obstacle in a dict, or all of them as arrays in an :class:`ObstacleTable` (what the node's
bound evaluation hands over: no Python object per obstacle, and the controller copies the
arrays whole into its obstacle table; with tens of obstacles the per-obstacle objects were a
sixth of the tick, ``benchmarks/controller_obstacles.py``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np


@dataclass
class ObstacleState:
    """One obstacle at the tick time: smoothed centre, velocity, acceleration, radius and rate."""

    centre: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    radius: float
    radius_rate: float
    stale: bool = False


class ObstacleTable(Mapping):
    """K obstacles at the tick time as arrays, one row each in the order of ``ids``: ``centre``,
    ``velocity``, ``acceleration`` (K, 3) [m, m/s, m/s²], ``radius``, ``radius_rate`` (K,) [m,
    m/s], ``stale`` (K,) bool (held still after their bound went stale). Read as a mapping it is
    {id: ObstacleState} (rows as views), for readers of one obstacle. Shapes and unique ids are
    checked here (ValueError); values are the tick's to check (a NaN gives the safe command)."""

    __slots__ = ("ids", "centre", "velocity", "acceleration", "radius", "radius_rate", "stale",
                 "_row")

    def __init__(self, ids, centre, velocity, acceleration, radius, radius_rate, stale=None):
        self.ids = tuple(ids)
        K = len(self.ids)
        self._row = {oid: k for k, oid in enumerate(self.ids)}
        if len(self._row) != K:
            raise ValueError(f"ObstacleTable: repeated ids in {list(self.ids)}")
        self.centre, self.velocity, self.acceleration = (
            _array(a, (K, 3), name) for a, name in ((centre, "centre"), (velocity, "velocity"),
                                                    (acceleration, "acceleration")))
        self.radius = _array(radius, (K,), "radius")
        self.radius_rate = _array(radius_rate, (K,), "radius_rate")
        self.stale = np.zeros(K, bool) if stale is None else np.asarray(stale, bool)
        if self.stale.shape != (K,):
            raise ValueError(f"ObstacleTable: stale has shape {self.stale.shape}, not ({K},)")

    @classmethod
    def trusted(cls, ids: tuple, centre, velocity, acceleration, radius, radius_rate,
                stale) -> ObstacleTable:
        """A table of arrays known to be of the right shapes and dtypes, ``ids`` a tuple of
        unique ids (the bound evaluation's, every tick: no checks, no copies)."""
        t = object.__new__(cls)
        t.ids, t.centre, t.velocity, t.acceleration = ids, centre, velocity, acceleration
        t.radius, t.radius_rate, t.stale, t._row = radius, radius_rate, stale, None
        return t

    @classmethod
    def of(cls, obstacles: Mapping[str, ObstacleState]) -> ObstacleTable:
        """The table of a dict {id: ObstacleState} (its order)."""
        states = list(obstacles.values())
        return cls(list(obstacles), [o.centre for o in states], [o.velocity for o in states],
                   [o.acceleration for o in states], [o.radius for o in states],
                   [o.radius_rate for o in states], [o.stale for o in states])

    def _rows(self) -> dict:
        if self._row is None:
            self._row = {oid: k for k, oid in enumerate(self.ids)}
        return self._row

    def __getitem__(self, oid: str) -> ObstacleState:
        k = self._rows()[oid]
        return ObstacleState(self.centre[k], self.velocity[k], self.acceleration[k],
                             float(self.radius[k]), float(self.radius_rate[k]),
                             bool(self.stale[k]))

    def __contains__(self, oid) -> bool:
        return oid in self._rows()

    def __iter__(self):
        return iter(self.ids)

    def __len__(self) -> int:
        return len(self.ids)


def _array(value, shape: tuple, name: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"ObstacleTable: {name} is not numbers ({exc})") from None
    if a.shape != shape:
        raise ValueError(f"ObstacleTable: {name} has shape {a.shape}, not {shape}")
    return a
