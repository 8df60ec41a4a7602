"""Time series of one run on the control grid t_k = k·dt, read from its rosbag2 bag (or taken
from an in-process :class:`~smooth_constraint_control.system.closed_loop.LoopRecord`): what the
metrics (:mod:`.report`) and the figures (:mod:`.figures`) read, the same arrays whichever way
the run was made. Imports no rclpy (the rosbags reader decodes the CDR with the definitions
embedded in the bag).

From a bag, per tick k (stamps are sim time, matched on the integer-nanosecond grid):

- τ_k: ``/effort_controller/commands`` labelled ``joints@t_k`` (:mod:`.command_msgs`), the
  commanded torque whose first difference is τ̇ (DESIGN.md, Metrics);
- q_k, q̇_k, applied effort: ``/joint_states`` stamped t_k;
- contact force: ``/contact_wrench`` stamped t_k (the force on the robot during step k-1);
- raw bounds in force at t_k: the latest ``/constraints/force_limit_preview`` /
  ``obstacle_preview`` stamped ≤ t_k, evaluated at t_k (zero-order hold, :mod:`.bounds`);
- smoothed bounds at t_k: the latest ``/constraints/smoothed_*`` stamped ≤ t_k evaluated at t_k
  with the smoother's own model (eq. 13 / eq. 16), exactly what the controller evaluates;
- controller diagnostics (``/whole_body_controller/diagnostics``, every ``diagnostics_every``
  ticks and on each new issue): status, fallback, solve time, slack, cumulative counters,
  lockstep misses.

The smoother publishes no timing, so a bag has no smoother solve times (``smoother_solve_time``
is empty); the in-process record has one per MPC step.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from smooth_constraint_control.contract import bound_msgs as bm
from smooth_constraint_control.contract import topics
from smooth_constraint_control.contract.command_msgs import command_from_msg
from smooth_constraint_control.contract.scenario import NS, Scenario
from smooth_constraint_control.recording.readers import read_rosbags

#: Topics a series needs (markers, /clock and the sim's diagnostics are not read).
SERIES_TOPICS = (topics.EFFORT_COMMANDS, topics.JOINT_STATES, topics.CONTACT_WRENCH,
                 topics.FORCE_LIMIT_PREVIEW, topics.OBSTACLE_PREVIEW, topics.SMOOTHED_FORCE_LIMITS,
                 topics.SMOOTHED_OBSTACLES, topics.SMOOTHED_OBSTACLE_RADII,
                 topics.CONTROLLER_DIAGNOSTICS)

#: The controller's message when it answered without the smoothed bounds of the MPC step.
LOCKSTEP_MISS = "did not arrive in time"


class SeriesError(RuntimeError):
    """A bag that does not hold a usable run (missing ticks, no command); the text says why."""


@dataclass
class ControllerLog:
    """Controller diagnostics samples: every tick in process, every N-th tick (and on each new
    issue) from a bag. Counters are cumulative over the run at each sample."""

    t: np.ndarray                 # (D,) sim time of the tick each sample describes [s]
    solve_time: np.ndarray        # (D,) that tick's QP solve time [s] (wall; DAQP's own timers
    #                               when the compiled build calls it)
    slack_max: np.ndarray         # (D,) max slack since the previous sample
    status: list
    fallback: list
    hard_failures: np.ndarray     # (D,) cumulative: first QP solve failed
    slack_used: np.ndarray        # (D,) cumulative: relaxed QP (slack) accepted
    safe_commands: np.ndarray     # (D,) cumulative: safe command sent
    lockstep_misses: np.ndarray   # (D,) bool: answered without the MPC step's bounds
    every_tick: bool              # True: one sample per tick (solve times are complete)

    def window(self, t_start: float, t_end: float = np.inf) -> np.ndarray:
        """Mask of the samples of the ticks t_start ≤ t ≤ t_end."""
        return (self.t >= t_start - 1e-9) & (self.t <= t_end + 1e-9)

    def count_since(self, name: str, t_start: float, t_end: float = np.inf) -> int:
        """Increase of a cumulative counter over the ticks t_start ≤ t ≤ t_end."""
        c = np.asarray(getattr(self, name), dtype=float)
        upto = c[self.t <= t_end + 1e-9]
        if upto.size == 0:
            return 0
        before = c[self.t < t_start - 1e-9]
        return int(upto[-1] - (before[-1] if before.size else 0.0))


@dataclass
class RunSeries:
    """One run's time series on the control grid (K ticks, n joints, nb bounds, no obstacles)."""

    source: str                   # "bag" or "in-process"
    scenario: str                 # scenario name
    dt: float
    t: np.ndarray                 # (K,) [s]
    tau: np.ndarray               # (K, n) commanded torque [N m]
    q: np.ndarray                 # (K, n) [rad]
    qd: np.ndarray                # (K, n) [rad/s]
    contact_force: np.ndarray     # (K, 3) force on the robot (world) during step k-1 [N]
    force_ids: tuple
    f_max: np.ndarray             # (K, nb) raw limit in force at t_k [N]
    f_bar: np.ndarray             # (K, nb) smoothed limit at t_k [N] (NaN before the first)
    obstacle_ids: tuple
    obstacles: np.ndarray         # (K, no, 3) real centres at t_k [m]
    obstacles_smoothed: np.ndarray  # (K, no, 3) smoothed centres at t_k [m]
    radii_smoothed: np.ndarray    # (K, no) smoothed radii at t_k (raw where none published) [m]
    controller: ControllerLog
    smoother_solve_time: np.ndarray = field(default_factory=lambda: np.zeros(0))  # [s] per MPC step
    meta: dict = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0

    # -- saving (the in-process runs keep their series in an .npz) -------------------------------
    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {f.name: getattr(self, f.name) for f in fields(self)
                  if isinstance(getattr(self, f.name), np.ndarray)}
        arrays.update({f"controller.{f.name}": np.asarray(getattr(self.controller, f.name))
                       for f in fields(ControllerLog) if f.name != "every_tick"})
        header = {"source": self.source, "scenario": self.scenario, "dt": self.dt,
                  "force_ids": list(self.force_ids), "obstacle_ids": list(self.obstacle_ids),
                  "every_tick": self.controller.every_tick, "meta": self.meta}
        np.savez_compressed(path, header=np.array(json.dumps(header, default=str)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "RunSeries":
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        header = json.loads(str(data.pop("header")))
        ctrl = {k.split(".", 1)[1]: data.pop(k) for k in list(data) if k.startswith("controller.")}
        for k in ("status", "fallback"):
            ctrl[k] = [str(s) for s in ctrl[k]]
        log = ControllerLog(**ctrl, every_tick=bool(header["every_tick"]))
        return cls(source=header["source"], scenario=header["scenario"], dt=float(header["dt"]),
                   force_ids=tuple(header["force_ids"]), obstacle_ids=tuple(header["obstacle_ids"]),
                   controller=log, meta=header["meta"], **data)


# -- from an in-process record ---------------------------------------------------------------------
def from_record(record) -> RunSeries:
    """The series of a :class:`~smooth_constraint_control.system.closed_loop.LoopRecord`."""
    meta = record.meta
    params = meta.get("parameters", {})
    ctrl_p = params.get("whole_body_controller", {})
    fb = list(record.controller_fallback)
    slack = np.array([f == "slack" for f in fb], dtype=float)
    safe = np.array([f == "safe" for f in fb], dtype=float)
    # a safe command after a failed solve counts as a hard failure too ("not_solved" = no solve)
    hard = slack + np.array([f == "safe" and s != "not_solved"
                             for f, s in zip(fb, record.controller_status)], dtype=float)
    log = ControllerLog(t=np.asarray(record.t, float),
                        solve_time=np.asarray(record.controller_solve_time, float),
                        slack_max=np.asarray(record.controller_slack, float),
                        status=list(record.controller_status), fallback=fb,
                        hard_failures=np.cumsum(hard), slack_used=np.cumsum(slack),
                        safe_commands=np.cumsum(safe),
                        lockstep_misses=np.zeros(len(fb), dtype=bool), every_tick=True)
    obstacle_ids = tuple(ctrl_p.get("obstacle_ids", ())) if record.obstacles.shape[1] else ()
    force_ids = tuple(params.get("constraint_smoother", {}).get("force_bound_ids", ())) \
        if record.f_max.shape[1] else ()
    return RunSeries(source="in-process", scenario=str(meta.get("scenario", "")),
                     dt=float(meta.get("dt", 1e-3)), t=np.asarray(record.t, float),
                     tau=np.asarray(record.tau, float), q=np.asarray(record.q, float),
                     qd=np.asarray(record.qd, float),
                     contact_force=np.asarray(record.contact_force, float),
                     force_ids=force_ids[:record.f_max.shape[1]],
                     f_max=np.asarray(record.f_max, float).reshape(len(record.t), -1),
                     f_bar=np.asarray(record.f_bar, float).reshape(len(record.t), -1),
                     obstacle_ids=obstacle_ids[:record.obstacles.shape[1]],
                     obstacles=np.asarray(record.obstacles, float),
                     obstacles_smoothed=np.asarray(record.obstacles_smoothed, float),
                     radii_smoothed=np.asarray(record.radii_smoothed, float),
                     controller=log,
                     smoother_solve_time=np.asarray(record.smoother_solve_time, float),
                     meta={"method": meta.get("method"), "task_mode": meta.get("task_mode")})


# -- from a bag ------------------------------------------------------------------------------------
def _read(bag_dir: Path) -> dict[str, list[tuple[int, Any]]]:
    """{topic: [(log_time, message)]} of the series topics (every one present), decoded by rosbags."""
    return {t: [] for t in SERIES_TOPICS} | read_rosbags(bag_dir, SERIES_TOPICS)


def _stamp_ns(header) -> int:
    return int(header.stamp.sec) * NS + int(header.stamp.nanosec)


def _latest(stamps_ns: np.ndarray, t_ns: np.ndarray) -> np.ndarray:
    """Index of the latest message stamped ≤ t for each t (-1 if none)."""
    return np.searchsorted(stamps_ns, t_ns, side="right") - 1


def _by_stamp(items, convert) -> tuple[np.ndarray, list]:
    """Messages converted and sorted by their stamp (the last one wins for a repeated stamp)."""
    table = {}
    for _, msg in items:
        value = convert(msg)
        if value is not None:
            table[int(round(value.stamp * NS))] = value
    keys = sorted(table)
    return np.array(keys, dtype=np.int64), [table[k] for k in keys]


def _diag_values(msg) -> tuple[str, dict[str, str], int]:
    for st in msg.status:
        if st.name == "whole_body_controller" or not msg.status[1:]:
            return st.message, {kv.key: kv.value for kv in st.values}, int(st.level)
    return "", {}, 0


def _controller_log(items) -> ControllerLog:
    rows = []
    for _, msg in items:
        message, v, _level = _diag_values(msg)
        try:
            t = float(v["stamp"])
        except (KeyError, ValueError):
            continue
        rows.append((t, float(v.get("solve_time_us", "nan")) * 1e-6,
                     float(v.get("slack_max", "nan")), v.get("status", ""), v.get("fallback", ""),
                     int(v.get("hard_failures", 0)), int(v.get("slack_used", 0)),
                     int(v.get("safe_commands", 0)), LOCKSTEP_MISS in message))
    rows.sort(key=lambda r: r[0])
    cols = list(zip(*rows)) if rows else [[] for _ in range(9)]
    return ControllerLog(t=np.array(cols[0], float), solve_time=np.array(cols[1], float),
                         slack_max=np.array(cols[2], float), status=list(cols[3]),
                         fallback=list(cols[4]), hard_failures=np.array(cols[5], float),
                         slack_used=np.array(cols[6], float), safe_commands=np.array(cols[7], float),
                         lockstep_misses=np.array(cols[8], dtype=bool), every_tick=False)


def _smoothed_obstacles(items_obst, items_radii):
    radii = {}
    for _, msg in items_radii:
        radii[_stamp_ns(msg.header)] = msg

    def convert(msg):
        try:
            return bm.smoothed_obstacles_from_msg(msg, radii.get(_stamp_ns(msg.header)))
        except bm.MessageError:
            return None
    return _by_stamp(items_obst, convert)


def _checked(convert):
    def wrapped(msg):
        try:
            return convert(msg)
        except bm.MessageError:
            return None
    return wrapped


def from_bag(bag_dir: str | Path, scenario: Scenario, *, every_state: bool = False) -> RunSeries:
    """The series of a recorded lockstep run of ``scenario`` (its dt, duration and the raw radii
    of its obstacles). Ticks at or after the scenario's end are dropped (the sim publishes its
    final state once more); SeriesError if the commanded ticks are not contiguous.
    ``every_state``: a real-time run, where not every state has its command: the ticks are
    those of the joint states in the bag (not necessarily contiguous: a recorder on a busy host
    can miss some), τ NaN where no command answered one."""
    msgs = _read(Path(bag_dir))
    dt_ns = scenario.dt_ns
    n_joints = len(scenario.q0)
    cmd = {}
    for _, m in msgs[topics.EFFORT_COMMANDS]:
        tau, stamp = command_from_msg(m, n_joints)
        if stamp is not None:
            cmd[int(round(stamp * NS))] = tau
    states = {_stamp_ns(m.header): m for _, m in msgs[topics.JOINT_STATES]}
    wrench = {_stamp_ns(m.header): m.wrench.force for _, m in msgs[topics.CONTACT_WRENCH]}
    end_ns = scenario.n_steps * dt_ns
    ticks = sorted(k for k in (states if every_state else cmd)
                   if k in states and k < end_ns and k % dt_ns == 0)
    if not ticks:
        raise SeriesError(f"{bag_dir}: no tick with a joint state" if every_state else
                          f"{bag_dir}: no tick with both a labelled command and a joint state")
    if every_state:
        missed = np.full(n_joints, np.nan)
        cmd = {k: cmd.get(k, missed) for k in ticks}
    grid = np.array(ticks, dtype=np.int64) if every_state else \
        np.arange(ticks[0], ticks[-1] + dt_ns, dt_ns, dtype=np.int64)
    missing = len(grid) - len(ticks)
    if missing:
        raise SeriesError(f"{bag_dir}: {missing} ticks missing between t = {ticks[0] / NS:.3f} s "
                          f"and {ticks[-1] / NS:.3f} s")
    t = grid / NS
    tau = np.array([cmd[k] for k in grid])
    q = np.array([np.asarray(states[k].position, float) for k in grid])
    qd = np.array([np.asarray(states[k].velocity, float) for k in grid])
    zero = np.zeros(3)
    force = np.array([[w.x, w.y, w.z] if (w := wrench.get(k)) is not None else zero for k in grid])

    fp_ns, fprev = _by_stamp(msgs[topics.FORCE_LIMIT_PREVIEW], _checked(bm.force_preview_from_msg))
    op_ns, oprev = _by_stamp(msgs[topics.OBSTACLE_PREVIEW], _checked(bm.obstacle_preview_from_msg))
    sf_ns, sforce = _by_stamp(msgs[topics.SMOOTHED_FORCE_LIMITS], _checked(bm.smoothed_force_from_msg))
    so_ns, sobst = _smoothed_obstacles(msgs[topics.SMOOTHED_OBSTACLES],
                                       msgs[topics.SMOOTHED_OBSTACLE_RADII])
    force_ids = tuple(scenario.force_bound_ids)
    obstacle_ids = tuple(scenario.obstacle_ids)
    radii_raw = np.array(scenario.obstacle_radii, float)
    K, nb, no = len(grid), len(force_ids), len(obstacle_ids)
    f_max = np.full((K, nb), np.nan)
    f_bar = np.full((K, nb), np.nan)
    real = np.full((K, no, 3), np.nan)
    smooth = np.full((K, no, 3), np.nan)
    rad = np.tile(radii_raw, (K, 1)) if no else np.zeros((K, 0))
    for i, j in enumerate(_latest(fp_ns, grid)):
        if j >= 0 and nb:
            f_max[i] = _reorder(fprev[j].ids, force_ids, fprev[j].at(t[i]))
    for i, j in enumerate(_latest(sf_ns, grid)):
        if j >= 0 and nb:
            f_bar[i] = _reorder(sforce[j].ids, force_ids, sforce[j].at(t[i])[0])
    for i, j in enumerate(_latest(op_ns, grid)):
        if j >= 0 and no:
            real[i] = _reorder(oprev[j].ids, obstacle_ids, oprev[j].at(t[i]))
    for i, j in enumerate(_latest(so_ns, grid)):
        if j >= 0 and no:
            s = sobst[j]
            smooth[i] = _reorder(s.ids, obstacle_ids, s.at(t[i])[0])
            rad[i] = _reorder(s.ids, obstacle_ids, s.radius_at(t[i], _reorder(obstacle_ids, s.ids, radii_raw))[0])
    log = _controller_log(msgs[topics.CONTROLLER_DIAGNOSTICS])
    return RunSeries(source="bag", scenario=scenario.name, dt=scenario.dt, t=t, tau=tau, q=q, qd=qd,
                     contact_force=force, force_ids=force_ids, f_max=f_max, f_bar=f_bar,
                     obstacle_ids=obstacle_ids, obstacles=real, obstacles_smoothed=smooth,
                     radii_smoothed=rad, controller=log, meta={"bag": str(bag_dir)})


def _reorder(ids_from, ids_to, values) -> np.ndarray:
    """Rows of ``values`` (ordered as ``ids_from``) in the order ``ids_to`` (NaN if absent)."""
    values = np.asarray(values, float)
    ids_from = list(ids_from)
    if list(ids_to) == ids_from:
        return values
    out = np.full((len(ids_to),) + values.shape[1:], np.nan)
    for i, k in enumerate(ids_to):
        if k in ids_from:
            out[i] = values[ids_from.index(k)]
    return out
