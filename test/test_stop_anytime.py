"""A Ctrl-C at any moment of a launch's start-up or shutdown: every node process exits 0 with no
traceback, and no bag without a message is left (node_support.stop_signals).

The system is started as ``ros2 launch`` starts the launch file's nodes: each the package's
installed executable behind the Node's ``prefix``, with ``--ros-args``, its name and its
parameter files, all in one process group as under a terminal, whose Ctrl-C reaches every process
of the group at once (``ros2 launch`` itself then sends nothing more for another 5 s). The
moments: the interpreters starting (20 ms, once env has blocked the signals), the node modules'
imports (0.3 s), the nodes built and
at the sim's start gate (2 s), and the shutdown (at once after the sim's end, during the others'
settle). Without the prefix's blocked signals the 20 ms moment ends in ``Fatal Python error:
init_import_site`` or a KeyboardInterrupt traceback (exit 1).

A node started by hand (``ros2 run``, no prefix) takes a Ctrl-C during its imports as a stop too:
the executable's entry (system.entry) installs the handlers before it imports the node's
module (without it: a KeyboardInterrupt traceback, killed by SIGINT).
"""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import conftest
from launch_stand_ins import launch
from smooth_constraint_control.recording.metadata import read_metadata_yaml
from smooth_constraint_control.system.launcher import write_params_file

BIN = Path(sys.executable).parent      # the venv's console scripts: what ros2 run finds installed


def _commands(monkeypatch, tmp_path, **arguments) -> list[tuple[str, list[str], dict]]:
    """(name, command line, environment) of each process the launch file starts, as
    launch_ros builds it: prefix, executable, --ros-args, name, parameter files; the launch's
    environment variables and the node's own."""
    _, actions = launch(monkeypatch, **arguments)
    env = {**os.environ, **{a.args[0]: a.args[1] for a in actions
                            if type(a).__name__ == "SetEnvironmentVariable"}}
    out = []
    for node in (a for a in actions if type(a).__name__ == "Node"):
        kw = node.kwargs
        *configs, values = kw["parameters"]
        files = [*configs, write_params_file(tmp_path, kw["name"], values, "launch")]
        cmd = [*shlex.split(kw.get("prefix", "")), str(BIN / kw["executable"]), "--ros-args",
               "-r", f"__node:={kw['name']}", *[a for f in files for a in ("--params-file", str(f))]]
        out.append((kw["name"], cmd, {**env, **kw.get("additional_env", {})}))
    return out


def _start_group(commands, log_dir: Path) -> dict[str, subprocess.Popen]:
    """Every process in one new process group (the first one's), as under a terminal."""
    procs, group = {}, 0
    for name, cmd, env in commands:
        with open(log_dir / f"{name}.log", "w") as log:
            proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                                    process_group=group)
        group = group or proc.pid
        procs[name] = proc
        conftest._STARTED.append(proc)
    return procs


def _sigint_held_or_caught(pid: int) -> bool:
    """The process blocks SIGINT (env's prefix has run) or catches it (a Python handler is in),
    from /proc/<pid>/status; a process that is gone counts as done."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return True
    fields = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
    bit = 1 << (signal.SIGINT - 1)
    return bool((int(fields["SigBlk"], 16) | int(fields["SigCgt"], 16)) & bit)


def _wait_all(procs, timeout: float) -> dict[str, int | None]:
    deadline = time.monotonic() + timeout
    for proc in procs.values():
        try:
            proc.wait(max(deadline - time.monotonic(), 0.1))
        except subprocess.TimeoutExpired:
            pass
    return {name: proc.poll() for name, proc in procs.items()}


@pytest.mark.parametrize("moment", [0.02, 0.3, 2.0, "sim_end"])
def test_a_ctrl_c_at_any_moment_stops_every_node_cleanly(monkeypatch, tmp_path, moment):
    bag = tmp_path / "bag"
    commands = _commands(monkeypatch, tmp_path, bag=str(bag), duration="0.3", method="mpc")
    assert all(c[1][:2] == ["env", "--block-signal=INT,TERM"] for c in commands)
    procs = _start_group(commands, tmp_path)
    group = procs["recorder"].pid
    try:
        if moment == "sim_end":
            procs["sim_bridge"].wait(180)
            assert procs["sim_bridge"].returncode == 0
        else:
            time.sleep(moment)
            # not before env has blocked the signals: the first instant of env's own start
            # (well under 1 ms, the one moment a Ctrl-C still ends a node with -2) is left out
            assert conftest.wait_for(lambda: all(_sigint_held_or_caught(p.pid)
                                                 for p in procs.values()), 30.0)
        os.killpg(group, signal.SIGINT)
        codes = _wait_all(procs, 60)
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait(5)
    logs = {name: (tmp_path / f"{name}.log").read_text() for name in procs}
    for name, text in logs.items():
        assert "Traceback" not in text and "Fatal Python error" not in text, (name, text)
    assert codes == dict.fromkeys(procs, 0), logs
    if bag.exists():        # a bag is left only with what it recorded
        assert read_metadata_yaml(bag)["message_count"] > 0, logs["recorder"]
    if moment == "sim_end":
        assert read_metadata_yaml(bag)["message_count"] > 0


def test_a_user_launch_prefix_replaces_the_signal_block(monkeypatch, tmp_path):
    """``ros2 launch --launch-prefix 'gdb --args'`` (launch applies one prefix per process):
    the launch file leaves the prefix to the user's."""
    commands = _commands(monkeypatch, tmp_path, **{"launch-prefix": "gdb --args"})
    assert all(c[1][0] == str(BIN / c[0]) for c in commands)


@pytest.mark.parametrize("after", [0.3, 0.6])
def test_a_ctrl_c_during_a_hand_started_nodes_imports_is_a_clean_stop(spawn, after):
    """``after`` s from the interpreter's own SIGINT handler (its start, before the site
    import), well inside the node's seconds of imports."""
    proc = spawn([str(BIN / "whole_body_controller")])
    assert conftest.wait_for(lambda: _sigint_held_or_caught(proc.pid), 30.0)
    time.sleep(after)
    code = conftest.stop_process(proc)
    out = proc.stdout.read()
    assert code == 0 and "Traceback" not in out, out
