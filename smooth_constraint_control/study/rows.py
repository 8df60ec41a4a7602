"""The rows of the main job: which scenario, smoother method and parameters each run has.

Rows (DESIGN.md, "Experiments"): E1 baseline (method ``none``; the controller's min-jerk term
W‖q̈ − q̈_prev‖², W = 1e-3, Q = I, R = 1e-6, in every E1 row: ``config/e1_force.yaml``) and E1
with the MPC of eq. 14; E2 (i) ``none``, (ii) eq. 19 with N_T = 1.5 s and α/β = 1e5, (iii) eq.
20-21 with the same, (iv) eq. 20-21 with α/β = 1e3 and the floor row (the obstacle never
moves), on three scenarios (:data:`E2_TABLES`): Table I itself (``e2_onto_tool.yaml``: the sphere
lands on the tool at 3.8 s), the "late approach" (``e2_obstacle.yaml``: it lands on the path
ahead of the tool) and Table I's on the Franka Panda (``e2_panda.yaml``); the alternatives ``linear_ramp``, ``quintic``, ``ruckig``, ``lowpass`` on E1
and on Table I's E2. Every row of one experiment and scenario runs the same controller; only the
smoother differs.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Sequence

from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.scenario_file import read_scenario_header

#: Table I of the paper: (max |τ| [N m], max |τ̇| [N m/s]) of rows (i)-(iv).
PAPER_TABLE_I = {"e2_i": (308.6, 32358.0), "e2_ii": (19.4, 1244.0), "e2_iii": (16.3, 531.0),
                 "e2_iv": (10.2, 339.0)}

ALTERNATIVE_METHODS = ("linear_ramp", "quintic", "ruckig", "lowpass")


#: Run length of each scenario with --quick [s]: past the last event that matters.
QUICK_DURATION = {"e1_force.yaml": 6.5, "e2_obstacle.yaml": 6.5, "e2_floor.yaml": 6.5,
                  "e2_onto_tool.yaml": 6.5, "e2_onto_tool_floor.yaml": 6.5, "e2_panda.yaml": 6.5,
                  "e2_panda_floor.yaml": 6.5}

#: The roman numerals of Table I's rows, in the paper's order.
ROMAN = ("i", "ii", "iii", "iv")


@dataclass(frozen=True)
class E2Table:
    """One E2 scenario run with Table I's rows (i)-(iv) and its floor row."""

    prefix: str         # row keys: <prefix>_i ... <prefix>_iv, <prefix>_floor
    title: str
    scenario: str
    floor_scenario: str
    paper: bool = True  # the paper's numbers beside (its robot, the LWR)

    @property
    def keys(self) -> tuple[str, ...]:
        """(i), (ii), (iii), (iv), floor."""
        return (*(f"{self.prefix}_{r}" for r in ROMAN), f"{self.prefix}_floor")


E2_TABLES = (
    E2Table("e2", "Table I: E2, the sphere jumps onto the tool", "e2_onto_tool.yaml",
            "e2_onto_tool_floor.yaml"),
    E2Table("e2late", "E2, late approach: the sphere jumps onto the path ahead of the tool",
            "e2_obstacle.yaml", "e2_floor.yaml"),
    E2Table("e2panda", "Table I's E2 on the Franka Panda (example-robot-data's stock URDF)",
            "e2_panda.yaml", "e2_panda_floor.yaml", paper=False),
)
TABLE_I = E2_TABLES[0]


@dataclass(frozen=True)
class Row:
    """One run of the main job."""

    key: str            # file-system name: results/bags/<key>
    experiment: str     # "E1" or "E2"
    label: str          # as in the table
    scenario: str       # config/ name of the scenario file
    method: str         # constraint_smoother method
    sets: dict = field(default_factory=dict)   # {"controller": {...}, "smoother": {...}}
    role: str = "paper"  # "baseline", "paper", "floor" or "alternative"

    @property
    def paper(self) -> tuple[float, float] | None:
        """The paper's (max |τ| [N m], max |τ̇| [N m/s]) of this row, if Table I has it."""
        return PAPER_TABLE_I.get(self.key)

    def spec(self) -> dict:
        return asdict(self)


def _e1(key, label, method, role="paper"):
    return Row(key, "E1", label, "e1_force.yaml", method, {}, role)


def _e2(key, label, method, smoother=None, role="paper", scenario=TABLE_I.scenario):
    return Row(key, "E2", label, scenario, method, {"smoother": dict(smoother)} if smoother else {},
               role)


#: eq. 19 / 20 weights of the obstacle MPC (β = 1; N_T = 1.5 s is the scenario's horizon)
_EQ19 = {"alpha": 1e5, "beta": 1.0}


def _table_rows(table: E2Table) -> tuple[Row, ...]:
    """Table I's rows (i)-(iv) and the floor row on one E2 scenario."""
    i, ii, iii, iv, floor = table.keys
    return (
        _e2(i, "(i) raw bound", "none", role="baseline", scenario=table.scenario),
        _e2(ii, "(ii) eq. 19, α/β = 1e5", "mpc", _EQ19, scenario=table.scenario),
        _e2(iii, "(iii) eq. 20-21, α/β = 1e5", "mpc_dynamic", _EQ19, scenario=table.scenario),
        _e2(iv, "(iv) eq. 20-21, α/β = 1e3", "mpc_dynamic", {**_EQ19, "alpha": 1e3},
            scenario=table.scenario),
        _e2(floor, "floor: obstacle never moves", "none", role="floor",
            scenario=table.floor_scenario),
    )


ROWS: tuple[Row, ...] = (
    _e1("e1_baseline", "baseline: raw bound + min-jerk term", "none", "baseline"),
    _e1("e1_mpc", "MPC smoothing (eq. 14)", "mpc"),
    *_table_rows(TABLE_I),
    *(_e1(f"e1_{m}", m, m, "alternative") for m in ALTERNATIVE_METHODS),
    *(_e2(f"e2_{m}", m, m, role="alternative") for m in ALTERNATIVE_METHODS),
    *(r for table in E2_TABLES[1:] for r in _table_rows(table)),
)
ROW_BY_KEY = {r.key: r for r in ROWS}


def scenario_duration(row: Row, quick: bool, duration: float | None = None) -> float:
    """The run length of ``row`` [s]: ``duration`` if given, else the scenario's or its quick cut."""
    if duration is not None:
        return float(duration)
    if quick:
        return QUICK_DURATION[row.scenario]
    return read_scenario_header(row.scenario).duration


def with_sets(rows: Sequence[Row], extra: dict) -> list[Row]:
    """The rows with ``--set`` overrides on top of their own (a sweep over one parameter)."""
    if not extra:
        return list(rows)
    out = []
    for r in rows:
        sets = {sec: dict(vals) for sec, vals in r.sets.items()}
        for sec, vals in extra.items():
            sets.setdefault(sec, {}).update(vals)
        out.append(Row(r.key, r.experiment, r.label, r.scenario, r.method, sets, r.role))
    return out


def select_rows(names: str | None) -> list[Row]:
    """Rows by key (comma separated; a prefix like ``e2`` selects every E2 row); all if None."""
    if not names:
        return list(ROWS)
    out = []
    for name in [n.strip() for n in names.split(",") if n.strip()]:
        hit = [r for r in ROWS if r.key == name] or [r for r in ROWS if r.key.startswith(name)]
        if not hit:
            raise ConfigError(f"--rows {name!r}: no such row (rows: {', '.join(ROW_BY_KEY)})")
        out += [r for r in hit if r not in out]
    return out
