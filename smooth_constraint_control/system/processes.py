"""The launcher's node processes: command lines, start, stop, and no orphan if the launcher dies."""

from __future__ import annotations

import ctypes
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from smooth_constraint_control.node_support.stop_signals import SIGNALS as STOP_SIGNALS

from .entry import EXECUTABLES

#: the system's nodes: the module each one's process runs
NODE_MODULE = {name: EXECUTABLES[name] for name in (
    "whole_body_controller", "constraint_smoother", "sim_bridge", "recorder")}


class RunError(RuntimeError):
    """The run could not start or a node failed."""


_PR_SET_PDEATHSIG = 1
_LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None


#: a node process starts with the stop signals blocked (node_support.stop_signals: held until its
#: own handlers are in, so a stop during the interpreter's start is no traceback); for a process
#: the launch file starts, coreutils' env (8.31+) blocks them, then execs
BLOCK_STOP_SIGNALS = ("env", "--block-signal=" + ",".join(s.name[3:] for s in STOP_SIGNALS))


def _die_with_launcher() -> None:  # runs in the child between fork and exec
    if _LIBC is not None:
        _LIBC.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    # the launcher stops its nodes with SIGINT: they must take it even when the launcher itself
    # was started with SIGINT ignored (a background job of a non-interactive shell, nohup), else
    # each would only go by SIGKILL after Process.stop's timeout; blocked until the node's
    # handlers are installed (STOP_SIGNALS)
    for s in STOP_SIGNALS:
        signal.signal(s, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)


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


#: [s] after the sim's end, before the others are stopped: a recorder that lags behind still gets
#: the controller's and the smoother's last samples (a DDS writer stopped with samples not yet
#: acknowledged drops them; under load a bag lost the run's last ~20 commands that way). The
#: launcher, the container and the launch file wait this long.
END_SETTLE = 1.0


def node_ros_arguments(name: str, param_files: Sequence[Path | str] = ()) -> list[str]:
    """The ROS arguments of one node of the system: its name, then its parameter files (later
    ones win); the same for its own process and for a node composed in the container."""
    args = ["--ros-args", "-r", f"__node:={name}"]
    for f in param_files:
        args += ["--params-file", str(f)]
    return args


def node_command(name: str, param_files: Sequence[Path] = (), extra: Sequence[str] = ()) -> list[str]:
    """The command line of one node of the system (``name`` in NODE_MODULE)."""
    return [sys.executable, "-m", NODE_MODULE[name], *node_ros_arguments(name, param_files), *extra]


#: the one process of a composed system (container.py)
CONTAINER = "container"
CONTAINER_MODULE = "smooth_constraint_control.system.container"


def container_arguments(param_files: dict[str, Sequence[Path]]) -> list[str]:
    """The container's arguments for the nodes of ``param_files`` (in its order): NAME=FILE,..."""
    return [f"{name}={','.join(str(f) for f in files)}" for name, files in param_files.items()]


def container_command(param_files: dict[str, Sequence[Path]]) -> list[str]:
    """The command line of the container running the nodes of ``param_files``."""
    return [sys.executable, "-m", CONTAINER_MODULE, *container_arguments(param_files)]


def start_process(name: str, param_files: list[Path], log_dir: Path, env: dict,
           extra: Sequence[str] = (), cmd: Sequence[str] | None = None) -> Process:
    """Start node ``name`` (or ``cmd``, logged as ``name``) in its own session."""
    cmd = list(cmd) if cmd is not None else node_command(name, param_files, extra)
    log = log_dir / f"{name}.log"
    with open(log, "w") as fh:
        # own session: a terminal's Ctrl-C reaches the launcher only, which stops the nodes in
        # order (the recorder last); PDEATHSIG: they go too if the launcher is killed
        popen = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env,
                                 start_new_session=True, preexec_fn=_die_with_launcher)
    return Process(name, popen, log)
