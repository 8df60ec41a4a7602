"""node_support.realtime.RealtimePriority: the loop's thread under SCHED_FIFO inside the block
only, a warning where refused; and the process's middleware threads raised with it (the sim's
``middleware_priority``, a free-running smoother's ``thread_priority``): inside the block every
thread Python did not start (Fast DDS's, of a live rclpy node) runs under SCHED_FIFO at that
priority, the loop's own thread at ``thread_priority``, Python's other threads as they were; after
the block every thread as before. The policies are read from /proc (the kernel's view), not
through the calls the code makes. And node_support.realtime.CpuLatency (the sim's
``cpu_dma_latency``): the request written as the kernel's binary int32 and held only inside the
block, read back from the kernel's own /dev/cpu_dma_latency where this machine lets us (its value
is the strictest request held); -1 asks nothing; a file that cannot be written gives one
warning, never an exception."""

from __future__ import annotations

import os
import struct
import threading
from pathlib import Path

import pytest

from conftest import fifo_permitted

rclpy = pytest.importorskip("rclpy")

from smooth_constraint_control.node_support.realtime import (CPU_DMA_LATENCY, CpuLatency,  # noqa: E402
                                                             RealtimePriority, middleware_threads)

needs_proc = pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="Linux only")


class _Log:
    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(("info", text))

    def warning(self, text):
        self.lines.append(("warning", text))


def _policy(tid: int) -> tuple[int, int]:
    """(policy, rt_priority) of a thread of this process, from /proc/self/task/TID/stat
    (fields 41 and 40; the command name in parentheses may hold spaces)."""
    stat = Path(f"/proc/self/task/{tid}/stat").read_text()
    fields = stat[stat.rindex(")") + 2:].split()   # fields[0] is field 3 (state)
    return int(fields[41 - 3]), int(fields[40 - 3])


def _all_policies() -> dict[int, tuple[int, int]]:
    out = {}
    for tid in map(int, os.listdir("/proc/self/task")):
        try:
            out[tid] = _policy(tid)
        except FileNotFoundError:    # ended meanwhile
            pass
    return out


def test_realtime_priority_inside_the_block_only_and_a_warning_when_refused(monkeypatch):
    """thread_priority: SCHED_FIFO at that priority inside the block where the host permits it
    (root here, or not: then the warning path), the thread's policy as before after it; 0 leaves
    the scheduler alone; a refused change is one warning, never an error."""
    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    log = _Log()
    with RealtimePriority(0, log):
        assert os.sched_getscheduler(0) == before[0]
    assert log.lines == []
    with RealtimePriority(7, log) as priority:
        inside = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
        applied = priority.applied
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    assert applied == (log.lines[0][0] == "info")
    if applied:
        assert inside == (os.SCHED_FIFO, 7)
    else:
        assert inside == before and "not permitted" in log.lines[0][1]

    monkeypatch.setattr(os, "sched_getaffinity", lambda _pid: {0})    # one CPU: left alone
    log = _Log()
    with RealtimePriority(50, log):
        assert os.sched_getscheduler(0) == before[0]
    assert [kind for kind, _ in log.lines] == ["warning"] and "one CPU" in log.lines[0][1]
    monkeypatch.undo()

    def refuse(*_args):
        raise PermissionError(1, "Operation not permitted")
    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    log = _Log()
    with RealtimePriority(50, log):
        assert os.sched_getscheduler(0) == before[0]
    assert [kind for kind, _ in log.lines] == ["warning"] and "SCHED_FIFO not permitted" in log.lines[0][1]


@pytest.fixture
def node():
    context = rclpy.Context()
    rclpy.init(context=context)
    n = rclpy.create_node("realtime_priority_probe", context=context)
    try:
        yield n
    finally:
        n.destroy_node()
        rclpy.shutdown(context=context)


@needs_proc
def test_the_middleware_threads_run_under_fifo_with_the_loop_and_are_restored(node):
    python_thread = threading.Thread(target=threading.Event().wait, args=(30.0,), daemon=True)
    python_thread.start()
    me = threading.get_native_id()
    before = _all_policies()
    native = middleware_threads()
    assert native, "a live rclpy node has middleware threads"
    assert me not in native and python_thread.native_id not in native
    log = _Log()
    with RealtimePriority(7, log, middleware=5) as priority:
        inside = _all_policies()
        raised = list(priority.middleware_threads)
        applied = priority.applied
    after = _all_policies()
    if not applied:      # the host refuses SCHED_FIFO: one warning, nothing changed
        assert [kind for kind, _ in log.lines] == ["warning"]
        assert inside == before and raised == []
        return
    assert inside[me] == (os.SCHED_FIFO, 7)
    assert inside[python_thread.native_id] == before[python_thread.native_id]
    assert sorted(raised) == sorted(t for t in native if t in inside)
    for tid in raised:
        assert inside[tid] == (os.SCHED_FIFO, 5), tid
    assert f"{len(raised)} middleware threads under 5" in log.lines[0][1]
    assert {t: p for t, p in after.items() if t in before} == \
        {t: p for t, p in before.items() if t in after}


@needs_proc
def test_middleware_zero_leaves_them_alone(node):
    before = _all_policies()
    with RealtimePriority(7, _Log(), middleware=0) as priority:
        inside = _all_policies()
        applied = priority.applied
    me = threading.get_native_id()
    assert priority.middleware_threads == []
    for tid in middleware_threads():
        if tid in before and tid in inside:
            assert inside[tid] == before[tid]
    if applied:
        assert inside[me] == (os.SCHED_FIFO, 7)


@needs_proc
@pytest.mark.parametrize("which, parameter, value, expected", [
    ("constraint_smoother", "free_running", True, 1),
    ("constraint_smoother", "free_running", False, 0),
    ("whole_body_controller", "lockstep", False, 40),
    ("whole_body_controller", "lockstep", True, 0)])
def test_a_node_spins_under_its_thread_priority_in_real_time_only(monkeypatch, which, parameter,
                                                                   value, expected):
    """The spin of ``ros2 run`` (each node's main): a free-running smoother under SCHED_FIFO
    ``thread_priority`` 1 and a real-time controller (lockstep false) under 40 (below the sim's
    50 / 49, the controller above the smoother), their middleware threads with them; in
    lockstep the default scheduler. The policy is the kernel's, read from /proc inside the spin."""
    import importlib

    from rclpy.parameter import Parameter
    from smooth_constraint_control.node_support import lifecycle
    module = importlib.import_module(f"{which}.node")
    node_class = {"constraint_smoother": "ConstraintSmootherNode",
                  "whole_body_controller": "WholeBodyControllerNode"}[which]
    seen = []

    def inside(node, stop):
        me = threading.get_native_id()
        seen.append((_policy(me), {t: p for t, p in _all_policies().items() if t != me}))
        return 0

    monkeypatch.setattr(lifecycle, "spin_until_stopped", inside)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = getattr(module, node_class)(context=context, parameter_overrides=[
        Parameter(parameter, value=value)])
    stop = lifecycle.StopSignals()
    before = _policy(threading.get_native_id())
    try:
        assert lifecycle.prioritised_spin(module._priority)(node, stop) == 0
    finally:
        stop.ignore()
        node.destroy_node()
        rclpy.shutdown(context=context)
    (mine, others), = seen
    assert _policy(threading.get_native_id()) == before            # restored after the spin
    if expected == 0:
        assert mine == before
        return
    if not fifo_permitted():    # where the host refuses it: a warning, nothing raised
        pytest.skip("SCHED_FIFO not permitted here, or one CPU")
    assert mine == (os.SCHED_FIFO, expected)
    assert (os.SCHED_FIFO, expected) in others.values()             # a middleware thread too


@needs_proc
def test_a_thread_that_ended_inside_the_block_is_not_touched_after(monkeypatch):
    """Its id may be another process's thread by the block's end: no sched_setscheduler on it
    (the others are restored as before)."""
    import smooth_constraint_control.node_support.realtime as realtime
    done = threading.Event()
    short = threading.Thread(target=done.wait, args=(5.0,))
    short.start()
    calls = []
    real = os.sched_setscheduler

    def recording(tid, policy, param):
        calls.append(tid)
        return real(tid, policy, param)

    monkeypatch.setattr(realtime, "middleware_threads", lambda: [short.native_id])
    monkeypatch.setattr(realtime.os, "sched_setscheduler", recording)
    tid = short.native_id
    with RealtimePriority(7, _Log(), middleware=5) as priority:
        raised = list(priority.middleware_threads)
        done.set()
        short.join()
        calls.clear()
    if raised:     # the host permits SCHED_FIFO: the thread was raised, and is left alone after
        assert raised == [tid] and tid not in calls and calls == [0]


def _kernel_latency() -> int:
    fd = os.open(CPU_DMA_LATENCY, os.O_RDONLY)
    try:
        return struct.unpack("=i", os.read(fd, 4))[0]
    finally:
        os.close(fd)


def _writable(path: str) -> bool:
    return os.path.exists(path) and os.access(path, os.R_OK | os.W_OK)


def test_the_request_is_written_as_an_int32_and_kept_open_inside_the_block(tmp_path):
    path = tmp_path / "latency"
    path.write_bytes(b"")
    log = _Log()
    with CpuLatency(25, log, path=str(path)) as request:
        assert request.applied
        assert struct.unpack("=i", path.read_bytes()) == (25,)
    assert not request.applied
    assert [kind for kind, _ in log.lines] == ["info"]


def test_minus_one_asks_nothing(tmp_path):
    path = tmp_path / "latency"
    path.write_bytes(b"untouched")
    with CpuLatency(-1, _Log(), path=str(path)) as request:
        assert not request.applied
    assert path.read_bytes() == b"untouched"


def test_a_file_that_cannot_be_written_gives_a_warning(tmp_path):
    log = _Log()
    with CpuLatency(0, log, path=str(tmp_path / "no" / "such" / "file")) as request:
        assert not request.applied
    assert len(log.lines) == 1 and log.lines[0][0] == "warning"
    assert "keep their idle states" in log.lines[0][1]


@pytest.mark.skipif(not _writable(CPU_DMA_LATENCY), reason=f"{CPU_DMA_LATENCY} not writable here")
def test_the_kernel_holds_the_request_inside_the_block_only():
    before = _kernel_latency()
    if before == 0:
        pytest.skip("another process holds a 0 us request already")
    with CpuLatency(0, _Log()) as request:
        assert request.applied and _kernel_latency() == 0
    assert _kernel_latency() == before
