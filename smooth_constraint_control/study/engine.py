"""The distributed engine of the study's runs (``montecarlo``, ``sweep``): Dask distributed.

Why Dask and not Ray, for this job: each task is one in-process closed loop (a few seconds of
pure Python and NumPy, no shared data between tasks, a small dict back), so the engine's work is
scheduling and surviving worker loss, which both do; Dask is a pure-Python install (Ray adds a
~100 MB binary with its own object store, raylet and dashboard processes, heavy on a two-core
machine), its ``LocalCluster`` needs no set-up, an existing cluster is one address
(``dask scheduler`` / ``dask worker``, over plain TCP), and its futures API is the
``concurrent.futures`` one the sweep already used. A worker that dies (killed, out of memory)
is restarted by its nanny and the scheduler reruns the task it held on another worker: only that
task is lost, and it is done again (a task lost on :data:`ALLOWED_FAILURES` workers in a row is
given up and reported as failed).

Each task's result is handed to the caller's ``done`` once, in the caller's process, as it
arrives (the caller writes its own per-task cache: resumable).
"""

from __future__ import annotations

import json
import logging
import os
import signal
import sys
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any, Callable, Iterable

import dask
from distributed import Client, LocalCluster, as_completed
from tqdm import tqdm

#: Worker losses a task may suffer before the scheduler gives it up (Dask's default: 3).
ALLOWED_FAILURES = 3


def dask_setup(worker) -> None:
    """Dask's preload hook, run in each local worker process as it starts: SIGINT ignored (the
    client stops the workers; a terminal's Ctrl-C would otherwise print a traceback from each)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _apply(fn: Callable[..., Any], args: tuple) -> Any:
    return fn(*args)


class EngineTaskFailed(RuntimeError):
    """A task raised, or was lost on too many workers; the message says which and why."""


class Engine(AbstractContextManager):
    """A Dask client: on a new local cluster of ``workers`` single-threaded worker processes, or
    on the existing scheduler at ``address`` (``tcp://host:8786``)."""

    def __init__(self, address: str | None = None, workers: int = 2):
        self.address, self.workers = address, max(1, int(workers))
        self.cluster: LocalCluster | None = None
        self.client: Client | None = None

    def __enter__(self) -> "Engine":
        # one task per worker thread at a time (the rest wait on the scheduler): a worker that
        # dies holds only the task it runs, and the last tasks go to whichever worker is free
        dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
                         "distributed.scheduler.worker-saturation": 1.0,
                         "distributed.worker.profile.enabled": False})
        if self.address:
            self.client = Client(self.address)
            return self
        # a terminal's Ctrl-C reaches the whole process group: each worker ignores it (the
        # preload below), so only this process takes it and stops them in order
        self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                    dashboard_address=None, silence_logs=logging.ERROR,
                                    preload=[__name__])
        self.client = Client(self.cluster)
        return self

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    @property
    def description(self) -> str:
        where = self.address or f"LocalCluster, {self.workers} worker processes x 1 thread"
        return f"dask distributed {dask.__version__} ({where})"

    def worker_pids(self) -> dict[str, int]:
        """{worker address: process id} of the workers now connected."""
        return self.client.run(os.getpid)

    def run(self, fn: Callable[..., Any], tasks: Iterable[tuple[str, tuple]],
            done: Callable[[str, Any], None], *, progress: bool = True, desc: str = "runs",
            initial: int = 0, total: int | None = None,
            postfix: Callable[[str, Any], str] | None = None) -> None:
        """``fn(*args)`` for each (name, args) of ``tasks`` on the workers; ``done(name, result)``
        for each result as it comes (once per task, in this process). Ctrl-C cancels what is
        left (the results already handed over stay); a failed task raises EngineTaskFailed
        after the others finished."""
        tasks = list(tasks)
        bar = tqdm(total=(total if total is not None else len(tasks) + initial), initial=initial,
                   unit="task", desc=desc, disable=not progress)
        # one batch with keys (desc, name): one task group, which the scheduler queues
        # (worker-saturation) instead of sending every task to a worker at once
        names = [name for name, _ in tasks]
        submitted = self.client.map(_apply, [fn] * len(tasks), [args for _, args in tasks],
                                    key=[(desc, name) for name in names], pure=False) \
            if tasks else []
        futures = dict(zip(submitted, names))
        failed = []
        try:
            for fut in as_completed(futures):
                name = futures[fut]
                try:
                    result = fut.result()
                except Exception as exc:  # noqa: BLE001 - the task's own error, or KilledWorker
                    failed.append(f"{name}: {type(exc).__name__}: {exc}")
                    continue
                finally:
                    bar.update(1)
                done(name, result)
                if postfix is not None:
                    bar.set_postfix_str(postfix(name, result), refresh=True)
        except KeyboardInterrupt:
            self.client.cancel(list(futures))
            raise
        finally:
            bar.close()
        if failed:
            raise EngineTaskFailed(f"{len(failed)} of {len(tasks)} tasks failed: "
                                   + "; ".join(failed[:5]))


def cached_result(path: Path, fingerprint: str) -> dict | None:
    """A task's kept result (a JSON file with its ``fingerprint``), or None if missing, unreadable
    or made by other code or inputs."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and doc.get("fingerprint") == fingerprint else None


def run_command(work: Callable[[], Any], kept: Path, again: str) -> tuple[Any, int | None]:
    """``work()`` for a command line: (its result, None), or (None, exit status) after one line on
    stderr: 130 on Ctrl-C (the finished tasks are kept in ``kept``; ``again`` says how to go on),
    1 when a task failed."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return work(), None
    except KeyboardInterrupt:
        print(f"interrupted: the finished ones are in {kept}; {again}", file=sys.stderr)
        return None, 130
    except EngineTaskFailed as exc:
        print(f"error: {exc}", file=sys.stderr)
        return None, 1
