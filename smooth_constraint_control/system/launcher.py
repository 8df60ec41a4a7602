"""The pip-path launcher: the three nodes and the recorder over ROS, as four processes (or
composed in one: ``description.LAYOUTS``).

    python -m smooth_constraint_control.system.run --scenario e2_obstacle.yaml --method mpc_dynamic \\
        --bag /tmp/e2_run [--duration 4.3] [--mode realtime] [--progress] \\
        [--set smoother.alpha=1e5 --set controller.min_jerk_weight=0.0] [--layout composed]

It is what ``ros2 launch smooth_constraint_control bringup.launch.py`` does on a Jazzy install,
with the same parameter files: each node gets its ``config/*.yaml`` and then a generated
parameter file holding the scenario's ``controller:`` / ``smoother:`` overrides and the command
line's ``--set`` (checked against the node's parameter table, so a misspelt name is an error,
not silently ignored). The simulation runs in lockstep (docs/lockstep_protocol.md) unless
``--mode realtime``. docs/system.md describes the whole procedure.

The nodes and their parameters are ``description.describe``'s, the same as the launch file's;
they start together (the recorder first), and the sim's step 0 waits for its start gate (each
node of the system matched on each topic it takes from the sim, the controller's commands
matched: ``description.start_gate``), so neither the controller, the smoother nor the bag
misses step 0. The launcher's probe (its own ROS context) follows /clock. The run ends when
sim_bridge exits at the scenario's end; the others are then stopped with SIGINT (the recorder
last, so it closes a complete bag). A recorded lockstep run is checked for completeness (one
/clock, /joint_states, /contact_wrench per step, one preview and smoothed message per MPC step).

Progress (``--progress``): a tqdm bar in sim seconds fed by the probe's own /clock subscription.
Ctrl-C / SIGTERM or a failing node stops every process (no orphan: the children also get
SIGTERM if the launcher itself dies); the exit code is non-zero if a node failed, 130 if
interrupted.
"""

from __future__ import annotations

import math
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import yaml
from tqdm import tqdm

from smooth_constraint_control.contract.paths import config_path
from smooth_constraint_control.contract.scenario import Scenario

from .bag_check import bag_problems
from .dds import environment, remove_zombie_segments, unless_set
from .description import SystemDescription, describe, process_groups, resolve_layout
from .launch_probe import Probe, check_alive
from .processes import CONTAINER, END_SETTLE, Process, RunError, container_command, start_process


def _yaml_value(v):
    """Numpy scalars/arrays and tuples to plain YAML values."""
    if hasattr(v, "tolist"):
        v = v.tolist()
    if isinstance(v, tuple):
        v = list(v)
    return v


def write_params_file(directory: Path, node: str, values: dict[str, Any], kind: str = "overrides") -> Path:
    path = directory / f"{node}.{kind}.yaml"
    doc = {"/**": {"ros__parameters": {k: _yaml_value(v) for k, v in values.items()}}}
    path.write_text(yaml.safe_dump(doc, sort_keys=True))
    return path


def param_files(description: SystemDescription, directory: Path) -> dict[str, list[Path]]:
    """{node: [its config/*.yaml, the generated file of its parameters]} (later files win)."""
    return {n.name: ([config_path(n.config)] if n.config else [])
            + [write_params_file(directory, n.name, n.parameters)] for n in description.nodes}


@dataclass
class RunResult:
    returncodes: dict[str, int]
    logs: dict[str, Path]
    bag: Path | None
    params: dict[str, dict[str, Any]] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)   # e.g. an incomplete bag
    wall_time: float = math.nan                         # s of the loop (_wait_for_sim)
    sim_time: float = math.nan                          # s of simulated time in wall_time

    @property
    def ok(self) -> bool:
        return all(rc == 0 for rc in self.returncodes.values()) and not self.problems

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second of the run (start gate excluded)."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.nan


@dataclass
class RunFolders:
    """Where a run writes: ``logs`` (the nodes' logs; the user's ``--logs`` folder is kept, a
    temporary one only when the run failed) and ``generated`` (parameter files, gate, DDS
    profile: removed at the end either way)."""

    logs: Path
    generated: Path
    keep_logs: bool

    @classmethod
    def make(cls, log_dir: str | Path | None, name: str) -> "RunFolders":
        logs = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix=f"run_{name}_"))
        generated = logs / "generated"
        generated.mkdir(parents=True, exist_ok=True)
        return cls(logs, generated, log_dir is not None)

    def clean(self, ok: bool) -> bool:
        """Remove what the run wrote for itself; True if the logs are still there."""
        shutil.rmtree(self.generated, ignore_errors=True)
        if ok and not self.keep_logs:
            shutil.rmtree(self.logs, ignore_errors=True)
            return False
        return True


def run_system(scenario_file: str | Path, *, method: str | None = None, bag: str | Path | None = None,
               sets: dict[str, dict[str, Any]] | None = None, timeout: float | None = None,
               log_dir: str | Path | None = None, progress: bool = False,
               duration: float | None = None, mode: str = "lockstep",
               recorder_params: Sequence[str] = (), composed: bool = False,
               layout: str = "processes") -> RunResult:
    """Run one scenario over ROS; record it to ``bag`` (a rosbag2 folder) if given.

    ``layout`` (``description.LAYOUTS``): the processes the nodes run in: one each, or all in one
    on one executor (``composed``, container.py; ``composed=True`` is the same); the same nodes,
    parameters and topics, the same numbers.

    ``duration`` replaces the scenario's run length (as ``run_in_process(duration=)``);
    ``mode`` is ``lockstep`` or ``realtime`` (run_config); ``recorder_params`` are extra
    ``name:=value`` parameters of the recorder (e.g. ``compression:=zstd``). What the run writes
    for itself is removed at the end (:class:`RunFolders`), and so are the shared-memory files
    of DDS participants that died without cleaning up (``dds.remove_zombie_segments``).
    """
    bag_path = Path(bag).resolve() if bag else None
    system = describe(scenario_file, method=method, sets=sets, duration=duration, mode=mode,
                      bag=bag_path, recorder_params=recorder_params)
    groups = process_groups(system.names, resolve_layout(layout, composed))
    scenario = system.scenario
    folders = RunFolders.make(log_dir, scenario.name)
    remove_zombie_segments()
    result = None
    try:
        wall_timeout = timeout if timeout is not None else 60.0 + 30.0 * scenario.duration
        result = _run(system, groups, folders, wall_timeout, progress)
        if bag_path is not None and mode == "lockstep" and result.returncodes.get("recorder", result.returncodes.get(CONTAINER)) == 0:
            result.problems.extend(bag_problems(bag_path, scenario))
    finally:
        kept = folders.clean(ok=result is not None and result.ok)
        remove_zombie_segments()
    if not kept:
        result.logs = {}
    return result


def _run(system: SystemDescription, groups, folders: RunFolders, wall_timeout: float,
         progress: bool) -> RunResult:
    """Start the nodes (the sim's start gate orders step 0), wait for the scenario's end, stop
    them in order."""
    logs, env = folders.logs, environment()
    files = param_files(system, folders.generated)
    procs: list[Process] = []
    probe = None
    try:
        bag = system.bag
        if bag is not None:
            bag.parent.mkdir(parents=True, exist_ok=True)
        for group in groups:
            own = {**env, **unless_set(env, system.environment(group))}
            if group.composed:
                cmd = container_command({n: files[n] for n in group.nodes})
                procs.append(start_process(CONTAINER, [], logs, own, cmd=cmd))
            else:
                procs.append(start_process(group.name, files[group.name], logs, own))
        sim = procs[-1]
        probe = Probe(env, follow_clock=progress)
        wall, span = _wait_for_sim(sim, procs, system.scenario, probe, wall_timeout, progress)
    except BaseException:
        for p in reversed(procs):
            p.stop()
        raise
    finally:
        if probe is not None:
            probe.close()
    codes = {sim.name: sim.popen.returncode}
    if bag is not None and sim.name != CONTAINER:   # a container settles itself
        time.sleep(END_SETTLE)
    for name in ("whole_body_controller", "constraint_smoother", "recorder"):
        for p in procs:
            if p.name == name:
                codes[name] = p.stop()
    return RunResult(codes, {p.name: p.log for p in procs}, bag, system.overrides,
                     wall_time=wall, sim_time=span)


def _wait_for_sim(sim: Process, procs: list[Process], scenario: Scenario, probe: Probe,
                  timeout: float, progress: bool) -> tuple[float, float]:
    """Wait for the sim's exit; (wall, sim) seconds from the first /clock the probe received to
    the sim's "scenario finished" diagnostics, published right after the final state (or to the
    last /clock when it follows them all): the loop's own time, not its start gate nor the end of
    the run after the final state, which the composed process spends settling and draining the
    recorder; (to its exit, the duration) when the probe missed both."""
    bar = None
    if progress:
        bar = tqdm(total=round(scenario.duration, 3), unit="sim s", desc=scenario.name,
                   bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} sim s "
                              "[{elapsed}<{remaining}]")
    deadline = time.monotonic() + timeout
    started = None
    try:
        while sim.alive():
            check_alive(procs, "during the run", skip=sim)
            if time.monotonic() > deadline:
                raise RunError(f"the run did not finish within {timeout:.0f} s (logs: {sim.log.parent})")
            t = probe.sim_time
            if t is not None and started is None:
                started = time.monotonic()
            if bar is not None and t is not None:
                bar.n = min(round(t, 3), bar.total)
                bar.refresh()
            time.sleep(0.05)
        if bar is not None and sim.popen.returncode == 0:
            bar.n = bar.total
            bar.refresh()
    finally:
        if bar is not None:
            bar.close()
    if started is None:
        return math.nan, scenario.duration
    (wall0, sim0), (wall1, sim1) = probe.first_clock, probe.last_clock
    span = scenario.duration - sim0          # the probe (best effort) may miss the first ones
    if probe.finished is not None and probe.finished > wall0:
        return probe.finished - wall0, span
    if sim1 >= scenario.duration - 0.5 * scenario.dt and wall1 > wall0:
        return wall1 - wall0, sim1 - sim0
    return time.monotonic() - started, scenario.duration
