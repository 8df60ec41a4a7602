"""Test-session set-up shared by every test.

- ROS isolation: each test session gets its own ROS_DOMAIN_ID (unless one is set) and
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, set before anything imports rclpy, inherited by every
  process a test starts; so concurrent test runs do not cross-talk.
- Processes: ``spawn`` starts a process in its own process group and the fixture stops it (SIGINT,
  then SIGKILL) at teardown; at the end of the session no process started by a test is left.
- A run of the whole suite (``make test``: every file of test/, no selection) leaves its counts,
  wall time and the machine's load in ``results/tests.this_machine.json`` (not committed), from
  which ``python -m smooth_constraint_control.study.report --readme-tests`` writes README's
  section on the tests.
"""

from __future__ import annotations

import json
import os
import platform
import random
import signal
import subprocess
import time
from datetime import datetime, timezone
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared"

if "ROS_DOMAIN_ID" not in os.environ:
    os.environ["ROS_DOMAIN_ID"] = str(random.SystemRandom().randint(1, 100))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "1")

_STARTED: list[subprocess.Popen] = []


def stop_process(proc: subprocess.Popen, sig=signal.SIGINT, timeout: float = 10.0) -> int:
    """Send ``sig`` to the process group, wait, escalate to SIGKILL; return the exit code."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
    return proc.returncode


def _default_sigint() -> None:   # in the child, between fork and exec
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture
def spawn():
    """spawn(cmd, **popen_kwargs) -> Popen in its own process group; stopped at teardown."""
    mine: list[subprocess.Popen] = []

    def _spawn(cmd, **kwargs):
        kwargs.setdefault("stdout", subprocess.PIPE)
        kwargs.setdefault("stderr", subprocess.STDOUT)
        kwargs.setdefault("text", True)
        # SIGINT at its default even if this test run was started with it ignored (a background
        # job of a non-interactive shell): the tests stop processes with SIGINT
        kwargs.setdefault("preexec_fn", _default_sigint)
        proc = subprocess.Popen(cmd, start_new_session=True, **kwargs)
        mine.append(proc)
        _STARTED.append(proc)
        return proc

    yield _spawn
    for proc in mine:
        stop_process(proc)


TEST_RUN = REPO / "results" / "tests.this_machine.json"


def pytest_sessionstart(session):
    session.config.stash.setdefault("scc_start", (time.monotonic(), os.getloadavg()))


def _whole_suite(config) -> bool:
    """The session collects every file of test/ with no -k/-m selection and no node ids."""
    args = [Path(a).resolve() for a in config.args]
    return (args == [REPO / "test"] and not config.getoption("keyword")
            and not config.getoption("markexpr") and not config.getoption("lf", False))


def _record_test_run(session) -> None:
    t0, load0 = session.config.stash.get("scc_start", (time.monotonic(), (0.0,) * 3))
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    stats = reporter.stats if reporter is not None else {}
    count = {k: len([r for r in stats.get(k, []) if getattr(r, "when", "call") in ("call", "setup")])
             for k in ("passed", "failed", "skipped", "error")}
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, text=True,
                                capture_output=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")), platform.processor()) \
        if Path("/proc/cpuinfo").exists() else platform.processor()
    TEST_RUN.parent.mkdir(exist_ok=True)
    TEST_RUN.write_text(json.dumps({
        "date": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"), "commit": commit,
        "collected": session.testscollected, **count, "wall_time": time.monotonic() - t0,
        "load_average": {"start": [round(x, 2) for x in load0],
                         "end": [round(x, 2) for x in os.getloadavg()]},
        "cpus": os.cpu_count(), "cpu": cpu}, indent=1) + "\n")


def pytest_sessionfinish(session, exitstatus):
    if _whole_suite(session.config) and session.testscollected:
        _record_test_run(session)
    left = [p for p in _STARTED if p.poll() is None]
    for p in left:
        stop_process(p, signal.SIGKILL)
    if left:
        session.config.stash.setdefault("scc_leftovers", []).extend(p.args for p in left)
        print(f"\nERROR: {len(left)} process(es) started by tests were still running: "
              f"{[p.args for p in left]}")
        session.exitstatus = 1


@pytest.fixture(scope="session")
def lwr():
    from smooth_constraint_control.models.robot_model import load_robot_model
    return load_robot_model(required_frames=["tool_tip"])


def wait_for(predicate, timeout: float, period: float = 0.05):
    """Poll ``predicate`` until it returns a truthy value or ``timeout`` s pass; return the value."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value or time.monotonic() > deadline:
            return value
        time.sleep(period)


def fifo_permitted() -> bool:
    """This process may take SCHED_FIFO (and has the two CPUs RealtimePriority asks for before
    it does): where not, the real-time tests skip, the host would be what they measure."""
    try:
        before = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, before[0], before[1])
    except (PermissionError, AttributeError):
        return False
    return len(os.sched_getaffinity(0)) >= 2
