"""The obstacles of one tick as one table (:class:`ObstacleBatch`): gathered once from the
``{id: ObstacleState}`` of the tick into the RobotState's buffer, which the native update and
the compiled pair kernel read in place (the compiled QP build copies it whole); why a tick's
obstacles could not be gathered (:func:`why_not_gathered`, the safe command's reason)."""

from __future__ import annotations

import math

import numpy as np

from .obstacle_table import ObstacleState, ObstacleTable

#: the columns of an obstacle table row (ObstacleBatch): centre, velocity, acceleration, radius,
#: radius rate; the layout the native update and the compiled kernels read
CENTRE, VELOCITY, ACCELERATION, RADIUS, RADIUS_RATE, WIDTH = (slice(0, 3), slice(3, 6),
                                                              slice(6, 9), 9, 10, 11)


#: up to this many obstacles ObstacleBatch.gather writes them a row at a time
FEW = 8


class ObstacleBatch:
    """The obstacles of one tick in a table: ``table`` (K, 11) holds one row per configured
    obstacle (``obstacle_ids`` order; columns :data:`CENTRE` ... :data:`RADIUS_RATE`),
    ``present`` (K,) flags the rows given this tick, ``ids``/``index`` those obstacles in the
    order given (``rows``: the same as a numpy index, a slice when every obstacle is given in
    the configured order, the common case: views instead of copies). The table is the
    RobotState's own buffer, which the native update and the pair kernel read in place and the
    compiled QP build copies whole into its workspace: one gather per tick (:meth:`gather`),
    then whole arrays (a per-obstacle Python step costs µs, and tens of obstacles made those
    steps most of the tick)."""

    __slots__ = ("ids", "index", "rows", "table", "present", "complete")

    def __init__(self, ids, index, table, present, complete):
        self.ids, self.index, self.table, self.present = ids, index, table, present
        self.complete = complete    # every configured obstacle, in the configured order
        self.rows = slice(None) if complete else index

    @classmethod
    def gather(cls, obstacles: dict[str, ObstacleState], ids_of_rows: list[str],
               row_of: dict[str, int], table: np.ndarray, present: np.ndarray,
               all_rows: np.ndarray):
        """The configured obstacles of ``obstacles`` (ids in ``row_of``; the others ignored)
        written into ``table``/``present`` (rows not given: flag 0, values left as they were;
        ``all_rows``: arange(K), the index of them all), or None when a value is not a number
        or has the wrong shape (the caller says which). An :class:`ObstacleTable` is copied
        array by array (:meth:`_gather_table`)."""
        if isinstance(obstacles, ObstacleTable):
            return cls._gather_table(obstacles, ids_of_rows, row_of, table, present, all_rows)
        ids = [oid for oid in obstacles if oid in row_of]
        states = [obstacles[oid] for oid in ids]
        K = len(ids)
        complete = ids == ids_of_rows
        rows = slice(None) if complete else np.array([row_of[oid] for oid in ids], np.int64)
        try:
            if K <= FEW:    # a row at a time (fewest numpy calls for a few obstacles, measured)
                for k, o in zip(range(K) if complete else rows.tolist(), states):
                    if len(o.centre) != 3 or len(o.velocity) != 3 or len(o.acceleration) != 3:
                        return None      # (a row's slice would broadcast one number)
                    row = table[k]
                    row[0:3], row[3:6], row[6:9] = o.centre, o.velocity, o.acceleration
                    row[9], row[10] = o.radius, o.radius_rate
            else:           # (one array per column group: a ragged one raises, never shifts)
                for columns, name in ((CENTRE, "centre"), (VELOCITY, "velocity"),
                                      (ACCELERATION, "acceleration")):
                    block = np.array([getattr(o, name) for o in states], dtype=float)
                    if block.shape != (K, 3):
                        return None
                    table[rows, columns] = block
                table[rows, 9] = [o.radius for o in states]
                table[rows, 10] = [o.radius_rate for o in states]
        except (TypeError, ValueError, AttributeError):
            return None
        if complete:
            present.fill(1)
            index = all_rows
        else:
            present.fill(0)
            present[rows] = 1
            index = rows
        return cls(ids, index, table, present, complete)

    @classmethod
    def _gather_table(cls, given: ObstacleTable, ids_of_rows, row_of, table, present, all_rows):
        """:meth:`gather` of a table: its configured rows copied whole (one call when it holds
        every configured obstacle in order), None when an array is not of its shape (replaced
        after the table was made: none may broadcast) or not numbers."""
        K = len(given.ids)
        try:
            c, v, a = given.centre, given.velocity, given.acceleration
            r, rd = given.radius, given.radius_rate
            if c.shape != (K, 3) or v.shape != (K, 3) or a.shape != (K, 3) \
                    or r.shape != (K,) or rd.shape != (K,):
                return None
            columns = (c, v, a, r[:, None], rd[:, None])
            if K == len(ids_of_rows) and list(given.ids) == ids_of_rows:
                np.concatenate(columns, axis=1, out=table)
                present.fill(1)
                return cls(list(given.ids), all_rows, table, present, True)
            pick = [k for k, oid in enumerate(given.ids) if oid in row_of]
            ids = [given.ids[k] for k in pick]
            rows = np.array([row_of[oid] for oid in ids], np.int64)
            table[rows] = np.concatenate(columns, axis=1)[pick]
        except (TypeError, ValueError, AttributeError):     # (not numbers)
            return None
        present.fill(0)
        present[rows] = 1
        return cls(ids, rows, table, present, False)

    @property
    def values(self) -> np.ndarray:
        """(K given, 11): their rows of the table, in the order given."""
        return self.table if self.complete else self.table[self.rows]

    @property
    def centre(self) -> np.ndarray:
        return self.values[:, CENTRE]

    @property
    def radius(self) -> np.ndarray:
        return self.values[:, RADIUS]

    def finite(self) -> bool:
        """Every number given finite (a finite sum of squares: a NaN or inf anywhere makes it
        non-finite, and one that overflowed on finite values is checked entry by entry)."""
        values = self.values.ravel()
        return math.isfinite(values.dot(values)) or bool(np.isfinite(values).all())

    def centres(self) -> dict[str, np.ndarray]:
        return dict(zip(self.ids, self.centre))

    def radii(self) -> dict[str, float]:
        return dict(zip(self.ids, self.radius.tolist()))



def why_not_gathered(obstacles: dict, configured) -> str:
    """Why the configured obstacles of a tick could not be gathered (ObstacleBatch.gather)."""
    for oid, o in obstacles.items():
        if oid not in configured:
            continue
        try:
            shapes = [np.shape(getattr(o, name)) for name in ("centre", "velocity", "acceleration")]
        except AttributeError as exc:
            return f"obstacle '{oid}': {exc}"
        if any(shape != (3,) for shape in shapes):
            return f"obstacle '{oid}': centre, velocity and acceleration are not 3 numbers each"
        try:
            finite = obstacle_finite(o)
        except (TypeError, ValueError):
            return f"obstacle '{oid}': its state is not numbers"
        if not finite:
            return f"non-finite state of obstacle '{oid}'"
    return "obstacles not usable"


def obstacle_finite(o: ObstacleState) -> bool:
    """Every number of an obstacle state finite (fast path: a finite sum of squares; else each
    checked)."""
    try:
        c, v, a = o.centre, o.velocity, o.acceleration
        total = c.dot(c) + v.dot(v) + a.dot(a) + o.radius + o.radius_rate
        if math.isfinite(total):
            return True
    except (AttributeError, TypeError, ValueError):  # not arrays: the general check below
        pass
    return bool(np.all(np.isfinite(o.centre)) and np.all(np.isfinite(o.velocity))
                and np.all(np.isfinite(o.acceleration)) and np.isfinite(o.radius)
                and np.isfinite(o.radius_rate))


class CentreOnly:
    """An obstacle known by its centre and radius only (RobotState.update's dict arguments), in
    the form ObstacleBatch.gather reads."""

    __slots__ = ("centre", "velocity", "acceleration", "radius", "radius_rate")

    def __init__(self, centre, radius: float):
        self.centre, self.radius = centre, radius
        self.velocity = self.acceleration = ZERO3
        self.radius_rate = 0.0


ZERO3 = np.zeros(3)
