"""For the duration of a real-time loop: a thread (and its process's middleware threads) under
SCHED_FIFO, :class:`RealtimePriority` (the ``thread_priority`` / ``middleware_priority``
parameters of the sim_bridge and the ``thread_priority`` of a free-running constraint_smoother,
as ros2_control's controller_manager ``thread_priority``); and a CPU latency request,
:class:`CpuLatency` (the sim_bridge's ``cpu_dma_latency``, as cyclictest's). No ROS import."""

from __future__ import annotations

import os
import struct
import threading

#: the kernel's PM QoS interface for the CPU latency (Documentation/power/pm_qos_interface.rst)
CPU_DMA_LATENCY = "/dev/cpu_dma_latency"


def middleware_threads() -> list[int]:
    """The native ids of this process's threads that Python did not start (the middleware's:
    Fast DDS's reception, event and discovery threads); none where /proc is not there."""
    python = {t.native_id for t in threading.enumerate()}
    try:
        return [tid for tid in map(int, os.listdir("/proc/self/task")) if tid not in python]
    except OSError:
        return []


class RealtimePriority:
    """The calling thread under SCHED_FIFO ``priority`` inside the ``with`` block, and the
    process's middleware threads (:func:`middleware_threads`) under SCHED_FIFO ``middleware``
    (0: left alone); every thread's policy as before after it (``priority`` 0: nothing changed).
    Not permitted here (no CAP_SYS_NICE, an rtprio limit, not Linux), or a single CPU (the loop
    would take it from the nodes it waits for): one warning and the threads keep their
    scheduler.

    Why the middleware threads too: the loop waits for the command a Fast DDS reception thread
    delivers, and its publishes take locks that thread and the event thread hold; at normal
    priority on a busy 2-core host they waited milliseconds for a CPU while the loop, under
    SCHED_FIFO, waited for them (about half the overruns of the loop alone under SCHED_FIFO,
    in interleaved 10 s and 20 s real-time E2 runs of `python -m smooth_constraint_control.system.run --mode realtime`). The loops: sim_bridge.sim_loop (the sim's real-time loop),
    constraint_smoother.node (a free-running smoother's spin). Threads the middleware starts
    inside the block keep the default scheduler; one that ended inside it is not touched after
    (its id may be another process's thread by then)."""

    def __init__(self, priority: int, logger, middleware: int = 0):
        self.priority, self.middleware, self.logger = priority, middleware, logger
        self._before = None
        self._others: list[tuple[int, int, os.sched_param]] = []

    @property
    def applied(self) -> bool:
        """The thread runs under SCHED_FIFO (inside the block)."""
        return self._before is not None

    @property
    def middleware_threads(self) -> list[int]:
        """The middleware threads under SCHED_FIFO ``middleware`` (inside the block)."""
        return [tid for tid, _, _ in self._others]

    def __enter__(self):
        if self.priority <= 0:
            return self
        if len(os.sched_getaffinity(0)) < 2:
            # the loop at RT priority would take the one CPU from the nodes it waits for
            self.logger.warning(f"thread_priority {self.priority}: one CPU only; the loop runs "
                                "under the default scheduler")
            return self
        try:
            before = (os.sched_getscheduler(0), os.sched_getparam(0))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
        except (OSError, AttributeError) as exc:
            self.logger.warning(f"thread_priority {self.priority}: SCHED_FIFO not permitted "
                                f"({exc}); the loop runs under the default scheduler")
            return self
        self._before = before
        if self.middleware > 0:
            self._raise_middleware()
        self.logger.info(f"the loop's thread runs under SCHED_FIFO priority {self.priority}"
                         + (f", {len(self._others)} middleware threads under {self.middleware}"
                            if self._others else ""))
        return self

    def _raise_middleware(self) -> None:
        for tid in middleware_threads():
            try:
                before = (os.sched_getscheduler(tid), os.sched_getparam(tid))
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(self.middleware))
            except ProcessLookupError:    # the thread ended meanwhile
                continue
            except OSError as exc:
                self.logger.warning(f"middleware_priority {self.middleware}: thread {tid} not "
                                    f"raised ({exc})")
                continue
            self._others.append((tid, *before))

    def __exit__(self, *_exc) -> None:
        for tid, policy, param in self._others:
            if not os.path.exists(f"/proc/self/task/{tid}"):
                continue              # ended: the id may belong to another process's thread now
            try:
                os.sched_setscheduler(tid, policy, param)
            except ProcessLookupError:
                pass
            except OSError as exc:
                self.logger.warning(f"middleware thread {tid}'s scheduler not restored: {exc}")
        self._others = []
        if self._before is not None:
            policy, param = self._before
            try:
                os.sched_setscheduler(0, policy, param)
            except OSError as exc:
                self.logger.warning(f"the loop's scheduler not restored: {exc}")
            self._before = None


class CpuLatency:
    """A CPU latency request of ``microseconds`` held inside the ``with`` block (-1: none): the
    value written to ``path`` as a binary int32, the file kept open (the kernel drops the
    request when it is closed), as cyclictest does for its measurement.

    Why: with 0 an idle CPU polls (cpuidle's POLL state) instead of halting. This VM's guest
    halts at once (the haltpoll driver with guest_halt_poll_ns = 0), and waking a halted
    virtual CPU is the host's business: a bare 1 kHz SCHED_FIFO loop with 0.5 ms of work per
    period (benchmarks/timer_floor.py, 5000 periods) overran in 0.06-0.62 % of its periods
    without, 0.02-0.06 % with the request (four interleaved pairs).
    The price: idle CPUs stay busy while the loop runs. Not permitted (not root) or no such
    file: one warning, nothing changed."""

    def __init__(self, microseconds: int, logger, path: str = CPU_DMA_LATENCY):
        self.microseconds, self.logger, self.path = int(microseconds), logger, path
        self._fd: int | None = None

    @property
    def applied(self) -> bool:
        """The request is held (inside the block)."""
        return self._fd is not None

    def __enter__(self):
        if self.microseconds < 0:
            return self
        try:
            fd = os.open(self.path, os.O_WRONLY)
        except OSError as exc:
            self.logger.warning(f"cpu_dma_latency {self.microseconds}: {self.path} not "
                                f"writable ({exc}); the CPUs keep their idle states")
            return self
        try:
            os.write(fd, struct.pack("=i", self.microseconds))
        except OSError as exc:
            os.close(fd)
            self.logger.warning(f"cpu_dma_latency {self.microseconds}: not accepted ({exc}); "
                                "the CPUs keep their idle states")
            return self
        self._fd = fd
        self.logger.info(f"CPU latency request {self.microseconds} us held while the loop runs "
                         f"({self.path})")
        return self

    def __exit__(self, *_exc) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
