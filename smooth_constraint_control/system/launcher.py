"""The pip-path launcher: the three nodes and the recorder as four processes, over ROS.

    python -m smooth_constraint_control.system.run --scenario e2_obstacle.yaml --method mpc_dynamic \\
        --bag results/e2_iv [--duration 4.3] [--mode realtime] [--progress] \\
        [--set smoother.alpha=1e5 --set controller.min_jerk_weight=0.0]

It is what ``ros2 launch smooth_constraint_control bringup.launch.py`` does on a Jazzy install,
with the same parameter files: each node gets its ``config/*.yaml`` and then a generated
parameter file holding the scenario's ``controller:`` / ``smoother:`` overrides and the command
line's ``--set`` (checked against the node's parameter table, so a misspelt name is an error,
not silently ignored). The simulation runs in lockstep (docs/lockstep_protocol.md) unless
``--mode realtime``. docs/system.md describes the whole procedure.

Order: recorder, smoother, controller start first; the launcher's probe (its own ROS context)
waits until it sees every endpoint of theirs, gives DDS discovery ``DISCOVERY_SETTLE`` s to pair
them up, counts the subscribers of each topic the simulation publishes and starts sim_bridge
with those counts as its start gate (``wait_subscribers``: step 0 only once every one of them is
matched, so neither the controller, the smoother nor the bag misses step 0). The run ends when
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
from .dds import environment, remove_zombie_segments
from .launch_probe import DISCOVERY_SETTLE, SIM_PUBLISHED, Probe, check_alive, wait_endpoints
from .processes import Process, RunError, start_process
from .run_config import NODE_CONFIG, node_overrides, scenario_for_run

#: [s] after the sim's end, before the others are stopped: a recorder that lags behind still gets
#: the controller's and the smoother's last samples (a DDS writer stopped with samples not yet
#: acknowledged drops them; under load a bag lost the run's last ~20 commands that way)
END_SETTLE = 1.0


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


def param_files_for(overrides: dict[str, dict[str, Any]], directory: Path) -> dict[str, list[Path]]:
    """{node: [its config/*.yaml, the generated overrides file]} (later files win)."""
    return {node: [config_path(cfg), write_params_file(directory, node, overrides[node])]
            for node, cfg in NODE_CONFIG.items()}


@dataclass
class RunResult:
    returncodes: dict[str, int]
    logs: dict[str, Path]
    bag: Path | None
    params: dict[str, dict[str, Any]] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)   # e.g. an incomplete bag
    wall_time: float = math.nan                         # s from step 0 to the sim's exit
    sim_time: float = math.nan                          # s of simulated time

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
               recorder_params: Sequence[str] = ()) -> RunResult:
    """Run one scenario over ROS; record it to ``bag`` (a rosbag2 folder) if given.

    ``duration`` replaces the scenario's run length (as ``run_in_process(duration=)``);
    ``mode`` is ``lockstep`` or ``realtime`` (run_config); ``recorder_params`` are extra
    ``name:=value`` parameters of the recorder (e.g. ``compression:=zstd``). What the run writes
    for itself is removed at the end (:class:`RunFolders`), and so are the shared-memory files
    of DDS participants that died without cleaning up (``dds.remove_zombie_segments``).
    """
    scenario = scenario_for_run(scenario_file, duration)
    overrides = node_overrides(scenario, sets or {}, method, duration=duration, mode=mode)
    bag_path = Path(bag).resolve() if bag else None
    if bag_path is not None and bag_path.exists():
        raise RunError(f"{bag_path}: the bag folder exists already")
    folders = RunFolders.make(log_dir, scenario.name)
    remove_zombie_segments()
    result = None
    try:
        wall_timeout = timeout if timeout is not None else 60.0 + 30.0 * scenario.duration
        result = _run(scenario, overrides, folders, bag_path, wall_timeout, progress,
                      recorder_params)
        if bag_path is not None and mode == "lockstep" and result.returncodes.get("recorder") == 0:
            result.problems.extend(bag_problems(bag_path, scenario))
    finally:
        kept = folders.clean(ok=result is not None and result.ok)
        remove_zombie_segments()
    if not kept:
        result.logs = {}
    return result


def _run(scenario: Scenario, overrides, folders: RunFolders, bag_path: Path | None,
         wall_timeout: float, progress: bool, recorder_params: Sequence[str]) -> RunResult:
    """Start the nodes behind the start gate, wait for the scenario's end, stop them in order."""
    logs, env = folders.logs, environment(folders.generated)
    param_files = param_files_for(overrides, folders.generated)
    procs: list[Process] = []
    probe = None
    try:
        if bag_path is not None:
            bag_path.parent.mkdir(parents=True, exist_ok=True)
            extra = ["-p", f"output:={bag_path}", "-p", "use_sim_time:=true"]
            for prm in recorder_params:
                extra += ["-p", prm]
            procs.append(start_process("recorder", [], logs, env, extra))
        for node in ("constraint_smoother", "whole_body_controller"):
            procs.append(start_process(node, param_files[node], logs, env, ["-p", "use_sim_time:=true"]))
        probe = Probe(env)
        wait_endpoints(probe, procs, [p.name for p in procs], timeout=60.0)
        time.sleep(DISCOVERY_SETTLE)
        counts = probe.subscriber_counts(SIM_PUBLISHED)
        gate = write_params_file(folders.generated, "sim_bridge", {
            "wait_subscribers": [f"{t}={n}" for t, n in counts.items() if n > 0] or [""]}, "gate")
        sim = start_process("sim_bridge", param_files["sim_bridge"] + [gate], logs, env)
        procs.append(sim)
        wall = _wait_for_sim(sim, procs, scenario, probe, wall_timeout, progress)
    except BaseException:
        for p in reversed(procs):
            p.stop()
        raise
    finally:
        if probe is not None:
            probe.close()
    codes = {"sim_bridge": sim.popen.returncode}
    if bag_path is not None:
        time.sleep(END_SETTLE)
    for name in ("whole_body_controller", "constraint_smoother", "recorder"):
        for p in procs:
            if p.name == name:
                codes[name] = p.stop()
    return RunResult(codes, {p.name: p.log for p in procs}, bag_path, overrides,
                     wall_time=wall, sim_time=scenario.duration)


def _wait_for_sim(sim: Process, procs: list[Process], scenario: Scenario, probe: Probe,
                  timeout: float, progress: bool) -> float:
    """Wait for the sim's exit; the wall seconds from its first /clock to its exit."""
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
    return time.monotonic() - started if started is not None else math.nan
