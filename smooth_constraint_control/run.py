"""Run the system over ROS on the pip path: the three nodes and the recorder as four processes.

    python -m smooth_constraint_control.run --scenario e2_obstacle.yaml --method mpc_dynamic \\
        --bag results/e2_iv [--set smoother.alpha=1e5 --set controller.min_jerk_weight=0.0]

It is what ``ros2 launch smooth_constraint_control bringup.launch.py`` does on a Jazzy install,
with the same parameter files: each node gets its ``config/*.yaml`` and then a generated
parameter file holding the scenario's ``controller:`` / ``smoother:`` overrides and the command
line's ``--set`` (checked against the node's parameter table, so a misspelt name is an error,
not silently ignored). The simulation runs in lockstep (docs/lockstep_protocol.md).

Order: recorder, smoother, controller start first; the simulation starts once the recorder is
subscribed to every recorded topic (so the bag misses nothing); the run ends when sim_bridge exits
at the scenario's end; the others are then stopped with SIGINT (the recorder last, so it closes a
complete bag). Ctrl-C or a failing node stops every process (no orphan); the exit code is
non-zero if any node failed.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import yaml

from . import topics
from .errors import ConfigError
from .paths import config_path
from .run_config import NODE_CONFIG, node_overrides, parse_sets
from .scenario import Scenario, load_scenario

NODE_MODULE = {"whole_body_controller": "whole_body_controller.node",
               "constraint_smoother": "constraint_smoother.node",
               "sim_bridge": "sim_bridge.node",
               "recorder": "smooth_constraint_control.recorder_node"}


class RunError(RuntimeError):
    """The run could not start or a node failed."""


def _yaml_value(v):
    """Numpy scalars/arrays and tuples to plain YAML values."""
    if hasattr(v, "tolist"):
        v = v.tolist()
    if isinstance(v, tuple):
        v = list(v)
    return v


def write_params_file(directory: Path, node: str, values: dict[str, Any]) -> Path:
    path = directory / f"{node}.overrides.yaml"
    doc = {"/**": {"ros__parameters": {k: _yaml_value(v) for k, v in values.items()}}}
    path.write_text(yaml.safe_dump(doc, sort_keys=True))
    return path


@dataclass
class Process:
    name: str
    popen: subprocess.Popen
    log: Path

    def alive(self) -> bool:
        return self.popen.poll() is None

    def stop(self, timeout: float = 20.0) -> int:
        if self.alive():
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(5)
        return self.popen.returncode


@dataclass
class RunResult:
    returncodes: dict[str, int]
    logs: dict[str, Path]
    bag: Path | None
    params: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return all(rc == 0 for rc in self.returncodes.values())


def _start(name: str, module: str, param_files: list[Path], log_dir: Path, env: dict,
           extra: Sequence[str] = ()) -> Process:
    cmd = [sys.executable, "-m", module, "--ros-args", "-r", f"__node:={name}"]
    for f in param_files:
        cmd += ["--params-file", str(f)]
    cmd += list(extra)
    log = log_dir / f"{name}.log"
    fh = open(log, "w")
    popen = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    fh.close()
    return Process(name, popen, log)


def _wait_recorder_subscribed(procs: list[Process], recorded: Sequence[str], timeout: float) -> None:
    """Block until every recorded topic has a subscriber (the recorder), or fail."""
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        probe = rclpy.create_node(f"run_probe_{os.getpid()}", context=ctx)
        deadline = time.monotonic() + timeout
        while True:
            for p in procs:
                if not p.alive():
                    raise RunError(f"{p.name} exited with {p.popen.returncode} at start-up "
                                   f"(log: {p.log})")
            if all(probe.count_subscribers(t) > 0 for t in recorded):
                break
            if time.monotonic() > deadline:
                missing = [t for t in recorded if probe.count_subscribers(t) == 0]
                raise RunError(f"recorder not subscribed after {timeout} s to {missing}")
            time.sleep(0.05)
        probe.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def run_system(scenario_file: str | Path, *, method: str | None = None, bag: str | Path | None = None,
               sets: dict[str, dict[str, Any]] | None = None, timeout: float | None = None,
               log_dir: str | Path | None = None, progress: bool = False) -> RunResult:
    """Run one scenario over ROS in lockstep; record it to ``bag`` (a rosbag2 folder) if given."""
    scenario = load_scenario(scenario_file)
    overrides = node_overrides(scenario, sets or {}, method)
    logs = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix=f"run_{scenario.name}_"))
    logs.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("PYTHONUNBUFFERED", "1")
    param_files = {node: [config_path(cfg), write_params_file(logs, node, overrides[node])]
                   for node, cfg in NODE_CONFIG.items()}
    procs: list[Process] = []
    bag_path = Path(bag).resolve() if bag else None
    wall_timeout = timeout if timeout is not None else 60.0 + 30.0 * scenario.duration
    try:
        if bag_path is not None:
            if bag_path.exists():
                raise RunError(f"{bag_path}: the bag folder exists already")
            bag_path.parent.mkdir(parents=True, exist_ok=True)
            procs.append(_start("recorder", NODE_MODULE["recorder"], [], logs, env,
                                ["-p", f"output:={bag_path}", "-p", "use_sim_time:=true"]))
        procs.append(_start("constraint_smoother", NODE_MODULE["constraint_smoother"],
                            param_files["constraint_smoother"], logs, env,
                            ["-p", "use_sim_time:=true"]))
        procs.append(_start("whole_body_controller", NODE_MODULE["whole_body_controller"],
                            param_files["whole_body_controller"], logs, env,
                            ["-p", "use_sim_time:=true"]))
        if bag_path is not None:
            _wait_recorder_subscribed(procs, _recorded_topics(), timeout=60.0)
        sim = _start("sim_bridge", NODE_MODULE["sim_bridge"], param_files["sim_bridge"], logs, env)
        procs.append(sim)
        _wait_for_sim(sim, procs, scenario, wall_timeout, progress)
    except BaseException:
        for p in reversed(procs):
            p.stop()
        raise
    codes = {}
    for p in procs:
        if p.name == "sim_bridge":
            codes[p.name] = p.popen.returncode
    for name in ("whole_body_controller", "constraint_smoother", "recorder"):
        for p in procs:
            if p.name == name:
                codes[name] = p.stop()
    return RunResult(codes, {p.name: p.log for p in procs}, bag_path, overrides)


def _recorded_topics() -> list[str]:
    return [t for t in topics.RECORDED_TOPICS if t != topics.SIM_DIAGNOSTICS]


def _wait_for_sim(sim: Process, procs: list[Process], scenario: Scenario, timeout: float,
                  progress: bool) -> None:
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=round(scenario.duration, 3), unit="sim s", desc=scenario.name,
                   bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} sim s "
                              "[{elapsed}<{remaining}]")
    deadline = time.monotonic() + timeout
    try:
        while sim.alive():
            for p in procs:
                if p is not sim and not p.alive():
                    raise RunError(f"{p.name} exited with {p.popen.returncode} during the run "
                                   f"(log: {p.log})")
            if time.monotonic() > deadline:
                raise RunError(f"the run did not finish within {timeout:.0f} s (logs: {sim.log.parent})")
            if bar is not None:
                t = _last_sim_time(sim.log)
                if t is not None:
                    bar.n = min(t, bar.total)
                    bar.refresh()
            time.sleep(0.1)
        if bar is not None:
            bar.n = bar.total
            bar.refresh()
    finally:
        if bar is not None:
            bar.close()


def _last_sim_time(log: Path) -> float | None:
    """The sim time of the sim's latest progress line (``t=<seconds>``), if any."""
    try:
        with open(log, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            fh.seek(max(fh.tell() - 4096, 0))
            tail = fh.read().decode(errors="replace")
    except OSError:
        return None
    import re
    found = re.findall(r"\bt=(\d+(?:\.\d+)?)", tail)
    return float(found[-1]) if found else None


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="e2_obstacle.yaml", help="scenario YAML (config/ name or path)")
    parser.add_argument("--method", default=None, help="constraint_smoother method (none, mpc, mpc_dynamic, ...)")
    parser.add_argument("--bag", default=None, help="record to this rosbag2 folder")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.NAME=VALUE",
                        help="parameter override, SECTION in controller, smoother, sim")
    parser.add_argument("--timeout", type=float, default=None, help="wall-clock limit [s]")
    parser.add_argument("--logs", default=None, help="folder for the nodes' logs")
    parser.add_argument("--progress", action="store_true", help="progress bar in sim seconds")
    args = parser.parse_args(argv)
    try:
        result = run_system(args.scenario, method=args.method, bag=args.bag,
                            sets=parse_sets(args.set), timeout=args.timeout, log_dir=args.logs,
                            progress=args.progress)
    except KeyboardInterrupt:
        print("interrupted: every process stopped", file=sys.stderr)
        return 130
    except (ConfigError, RunError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    for name, rc in result.returncodes.items():
        print(f"{name}: exit {rc} (log {result.logs[name]})")
    if result.bag:
        print(f"bag: {result.bag}")
    return 0 if result.ok else 1


if __name__ == "__main__":
    sys.exit(main())
