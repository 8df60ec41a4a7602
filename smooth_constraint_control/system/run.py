"""Run the system over ROS on the pip path: the three nodes and the recorder as four processes.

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

import argparse
import ctypes
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import yaml

from smooth_constraint_control.contract import topics
from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.paths import config_path
from .run_config import MODES, NODE_CONFIG, node_overrides, parse_sets, scenario_for_run
from smooth_constraint_control.contract.scenario import Scenario

NODE_MODULE = {"whole_body_controller": "whole_body_controller.node",
               "constraint_smoother": "constraint_smoother.node",
               "sim_bridge": "sim_bridge.node",
               "recorder": "smooth_constraint_control.recording.recorder_node"}

#: The endpoints each node creates at start-up (DESIGN.md topic table); the start gate waits
#: until the probe sees all of them. use_sim_time adds a /clock subscription.
ENDPOINTS = {
    "recorder": {"sub": set(topics.RECORDED_TOPICS), "pub": set()},
    "constraint_smoother": {
        "sub": {topics.CLOCK, topics.FORCE_LIMIT_PREVIEW, topics.OBSTACLE_PREVIEW},
        "pub": {topics.SMOOTHED_FORCE_LIMITS, topics.SMOOTHED_OBSTACLES,
                topics.SMOOTHED_OBSTACLE_RADII, topics.MARKERS}},
    "whole_body_controller": {
        "sub": {topics.CLOCK, topics.JOINT_STATES, topics.CONTACT_WRENCH, topics.SMOOTHED_OBSTACLES,
                topics.SMOOTHED_OBSTACLE_RADII, topics.SMOOTHED_FORCE_LIMITS},
        "pub": {topics.EFFORT_COMMANDS, topics.CONTROLLER_DIAGNOSTICS}},
}
SIM_PUBLISHED = (topics.CLOCK, topics.JOINT_STATES, topics.CONTACT_WRENCH,
                 topics.FORCE_LIMIT_PREVIEW, topics.OBSTACLE_PREVIEW, topics.SIM_DIAGNOSTICS)

#: Wall seconds between "the probe sees every endpoint" and starting the sim: time for the other
#: participants to find each other (two lease announcements of DISCOVERY_PROFILE).
DISCOVERY_SETTLE = 1.0
#: [s] after the sim's end, before the others are stopped: a recorder that lags behind still gets
#: the controller's and the smoother's last samples (a DDS writer stopped with samples not yet
#: acknowledged drops them; under load a bag lost the run's last ~20 commands that way)
END_SETTLE = 1.0

#: Fast DDS participant profile for the run's processes (unless the user set one): the default
#: announces a new participant 5 times at 0.1 s and then only every 3 s, so with five
#: participants on one host two of them often find each other only after ~3.5 s (measured
#: here); 20 initial announcements and one every 0.5 s bring it under ~0.5 s.
DISCOVERY_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="smooth_constraint_control_run" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
"""
PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


class RunError(RuntimeError):
    """The run could not start or a node failed."""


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


# -- processes ---------------------------------------------------------------------------------
_PR_SET_PDEATHSIG = 1
_LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None


def _die_with_launcher() -> None:  # runs in the child between fork and exec
    if _LIBC is not None:
        _LIBC.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    # the launcher stops its nodes with SIGINT: they must take it even when the launcher itself
    # was started with SIGINT ignored (a background job of a non-interactive shell, nohup), else
    # each would only go by SIGKILL after Process.stop's timeout
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


@dataclass
class Process:
    name: str
    popen: subprocess.Popen
    log: Path

    def alive(self) -> bool:
        return self.popen.poll() is None

    def stop(self, timeout: float = 20.0) -> int:
        """SIGINT, wait, then SIGKILL; the exit code (negative = killed by that signal)."""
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


def node_command(name: str, param_files: Sequence[Path] = (), extra: Sequence[str] = ()) -> list[str]:
    """The command line of one node of the system (``name`` in NODE_MODULE)."""
    cmd = [sys.executable, "-m", NODE_MODULE[name], "--ros-args", "-r", f"__node:={name}"]
    for f in param_files:
        cmd += ["--params-file", str(f)]
    return cmd + list(extra)


def _start(name: str, param_files: list[Path], log_dir: Path, env: dict,
           extra: Sequence[str] = ()) -> Process:
    cmd = node_command(name, param_files, extra)
    log = log_dir / f"{name}.log"
    with open(log, "w") as fh:
        # own session: a terminal's Ctrl-C reaches the launcher only, which stops the nodes in
        # order (the recorder last); PDEATHSIG: they go too if the launcher is killed
        popen = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env,
                                 start_new_session=True, preexec_fn=_die_with_launcher)
    return Process(name, popen, log)


# -- the probe: start gate and progress --------------------------------------------------------
class Probe:
    """The launcher's own ROS participant: sees the graph, follows /clock (best effort)."""

    def __init__(self, env: dict):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        self._rclpy = rclpy
        saved = {k: os.environ.get(k) for k in PROFILE_VARS}
        os.environ.update({k: env[k] for k in PROFILE_VARS if k in env})  # read at participant creation
        try:
            self.ctx = Context()
            rclpy.init(context=self.ctx)
            self.node = rclpy.create_node(f"run_probe_{os.getpid()}", context=self.ctx,
                                          start_parameter_services=False)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        self.sim_time: float | None = None
        self.node.create_subscription(
            Clock, topics.CLOCK, self._on_clock,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self._executor = SingleThreadedExecutor(context=self.ctx)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name="run_probe", daemon=True)
        self._thread.start()

    def _on_clock(self, msg) -> None:
        self.sim_time = msg.clock.sec + msg.clock.nanosec * 1e-9

    def _spin(self) -> None:
        try:
            while self.ctx.ok():
                self._executor.spin_once(timeout_sec=0.05)
        except Exception:  # noqa: BLE001 - the context was shut down under the spin
            pass

    def missing_endpoints(self, node: str) -> list[str]:
        """Expected endpoints of ``node`` the probe does not see yet."""
        want = ENDPOINTS[node]
        try:
            subs = {t for t, _ in self.node.get_subscriber_names_and_types_by_node(node, "/")}
            pubs = {t for t, _ in self.node.get_publisher_names_and_types_by_node(node, "/")}
        except Exception:  # noqa: BLE001 - NodeNameNonExistentError: not discovered yet
            return [f"node {node}"]
        return ([f"{node} subscription {t}" for t in sorted(want["sub"] - subs)]
                + [f"{node} publisher {t}" for t in sorted(want["pub"] - pubs)])

    def subscriber_counts(self, names: Sequence[str]) -> dict[str, int]:
        return {t: self.node.count_subscribers(t) for t in names}

    def close(self) -> None:
        self._rclpy.try_shutdown(context=self.ctx)
        self._thread.join(2.0)


def _wait_endpoints(probe: Probe, procs: list[Process], nodes: Sequence[str], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while True:
        _check_alive(procs, "at start-up")
        missing = [m for n in nodes for m in probe.missing_endpoints(n)]
        if not missing:
            return
        if time.monotonic() > deadline:
            raise RunError(f"not discovered after {timeout} s: {', '.join(missing)}")
        time.sleep(0.05)


def _check_alive(procs: list[Process], when: str, skip: Process | None = None) -> None:
    for p in procs:
        if p is not skip and not p.alive():
            raise RunError(f"{p.name} exited with {p.popen.returncode} {when} (log: {p.log})")


def _environment(logs: Path) -> dict:
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("PYTHONUNBUFFERED", "1")
    if not any(env.get(k) for k in PROFILE_VARS):
        profile = logs / "fastdds_discovery.xml"
        profile.write_text(DISCOVERY_PROFILE)
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    return env


# -- the run -----------------------------------------------------------------------------------
def run_system(scenario_file: str | Path, *, method: str | None = None, bag: str | Path | None = None,
               sets: dict[str, dict[str, Any]] | None = None, timeout: float | None = None,
               log_dir: str | Path | None = None, progress: bool = False,
               duration: float | None = None, mode: str = "lockstep",
               recorder_params: Sequence[str] = ()) -> RunResult:
    """Run one scenario over ROS; record it to ``bag`` (a rosbag2 folder) if given.

    ``duration`` replaces the scenario's run length (as ``run_in_process(duration=)``);
    ``mode`` is ``lockstep`` or ``realtime`` (run_config); ``recorder_params`` are extra
    ``name:=value`` parameters of the recorder (e.g. ``compression:=zstd``).
    """
    scenario = scenario_for_run(scenario_file, duration)
    overrides = node_overrides(scenario, sets or {}, method, duration=duration, mode=mode)
    logs = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix=f"run_{scenario.name}_"))
    logs.mkdir(parents=True, exist_ok=True)
    env = _environment(logs)
    param_files = param_files_for(overrides, logs)
    procs: list[Process] = []
    bag_path = Path(bag).resolve() if bag else None
    wall_timeout = timeout if timeout is not None else 60.0 + 30.0 * scenario.duration
    probe = None
    try:
        if bag_path is not None:
            if bag_path.exists():
                raise RunError(f"{bag_path}: the bag folder exists already")
            bag_path.parent.mkdir(parents=True, exist_ok=True)
            extra = ["-p", f"output:={bag_path}", "-p", "use_sim_time:=true"]
            for prm in recorder_params:
                extra += ["-p", prm]
            procs.append(_start("recorder", [], logs, env, extra))
        for node in ("constraint_smoother", "whole_body_controller"):
            procs.append(_start(node, param_files[node], logs, env, ["-p", "use_sim_time:=true"]))
        probe = Probe(env)
        _wait_endpoints(probe, procs, [p.name for p in procs], timeout=60.0)
        time.sleep(DISCOVERY_SETTLE)
        counts = probe.subscriber_counts(SIM_PUBLISHED)
        gate = write_params_file(logs, "sim_bridge", {
            "wait_subscribers": [f"{t}={n}" for t, n in counts.items() if n > 0] or [""]}, "gate")
        sim = _start("sim_bridge", param_files["sim_bridge"] + [gate], logs, env)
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
    result = RunResult(codes, {p.name: p.log for p in procs}, bag_path, overrides,
                       wall_time=wall, sim_time=scenario.duration)
    if bag_path is not None and mode == "lockstep" and codes.get("recorder") == 0:
        result.problems.extend(bag_problems(bag_path, scenario))
    return result


def _wait_for_sim(sim: Process, procs: list[Process], scenario: Scenario, probe: Probe,
                  timeout: float, progress: bool) -> float:
    """Wait for the sim's exit; the wall seconds from its first /clock to its exit."""
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=round(scenario.duration, 3), unit="sim s", desc=scenario.name,
                   bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} sim s "
                              "[{elapsed}<{remaining}]")
    deadline = time.monotonic() + timeout
    started = None
    try:
        while sim.alive():
            _check_alive(procs, "during the run", skip=sim)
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


def bag_problems(bag: Path, scenario: Scenario) -> list[str]:
    """What a complete lockstep bag misses: per-step and per-MPC-step message counts."""
    from smooth_constraint_control.recording.metadata import read_metadata_yaml
    try:
        info = read_metadata_yaml(bag)
    except Exception as exc:  # noqa: BLE001 - reported as a problem of the run
        return [f"{bag}: no readable metadata.yaml ({exc})"]
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in info["topics_with_message_count"]}
    n = scenario.n_steps
    mpc = -(-n // scenario.mpc_every)
    want = {topics.CLOCK: n + 1, topics.JOINT_STATES: n + 1, topics.CONTACT_WRENCH: n + 1,
            topics.OBSTACLE_PREVIEW: mpc, topics.FORCE_LIMIT_PREVIEW: mpc,
            topics.EFFORT_COMMANDS: n}
    if scenario.obstacle_ids:
        want[topics.SMOOTHED_OBSTACLES] = mpc
    if scenario.force_bound_ids:
        want[topics.SMOOTHED_FORCE_LIMITS] = mpc
    return [f"bag incomplete: {topic} has {counts.get(topic, 0)} messages, expected "
            f"{'at least ' if topic == topics.EFFORT_COMMANDS else ''}{n_want}"
            for topic, n_want in want.items()
            if counts.get(topic, 0) < n_want
            or (counts.get(topic, 0) != n_want and topic != topics.EFFORT_COMMANDS)]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="e2_obstacle.yaml", help="scenario YAML (config/ name or path)")
    parser.add_argument("--method", default=None, help="constraint_smoother method (none, mpc, mpc_dynamic, ...)")
    parser.add_argument("--bag", default=None, help="record to this rosbag2 folder")
    parser.add_argument("--duration", type=float, default=None,
                        help="run length [sim s] instead of the scenario's")
    parser.add_argument("--mode", default="lockstep", choices=MODES,
                        help="lockstep (deterministic, default) or realtime (free-running)")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.NAME=VALUE",
                        help="parameter override, SECTION in controller, smoother, sim")
    parser.add_argument("--record-param", action="append", default=[], metavar="NAME:=VALUE",
                        help="recorder parameter, e.g. compression:=zstd")
    parser.add_argument("--timeout", type=float, default=None, help="wall-clock limit [s]")
    parser.add_argument("--logs", default=None, help="folder for the nodes' logs")
    parser.add_argument("--progress", action="store_true", help="progress bar in sim seconds")
    args = parser.parse_args(argv)

    def on_sigterm(_signum, _frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        result = run_system(args.scenario, method=args.method, bag=args.bag,
                            sets=parse_sets(args.set), timeout=args.timeout, log_dir=args.logs,
                            progress=args.progress, duration=args.duration, mode=args.mode,
                            recorder_params=args.record_param)
    except KeyboardInterrupt:
        print("interrupted: every process stopped", file=sys.stderr)
        return 130
    except (ConfigError, RunError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGTERM, previous)
    for name, rc in result.returncodes.items():
        print(f"{name}: exit {rc} (log {result.logs[name]})")
    print(f"sim {result.sim_time:.3f} s in {result.wall_time:.1f} s wall: real-time factor "
          f"{result.real_time_factor:.3f}")
    for problem in result.problems:
        print(f"error: {problem}", file=sys.stderr)
    if result.bag:
        print(f"bag: {result.bag}")
    return 0 if result.ok else 1


if __name__ == "__main__":
    sys.exit(main())
