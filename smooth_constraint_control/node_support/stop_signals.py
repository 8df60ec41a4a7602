"""SIGINT and SIGTERM as a request to stop, from the first moment of a node's process.

A Ctrl-C that reaches a Python process before any handler of its own is a KeyboardInterrupt
wherever the interpreter is: in its site import it is ``Fatal Python error: init_import_site``,
in the node's imports a traceback, both exit 1. So the launchers start every node process with
both signals *blocked* (held by the kernel, not lost): ``system.processes.start_process`` in its
child before the exec, the launch file by the ``env --block-signal`` prefix
(``system.processes.BLOCK_STOP_SIGNALS``). The executable's entry (system.entry) installs
:class:`StopSignals` before anything heavy is imported, and installing them unblocks both: a
signal held so far arrives then and is a stop request like any later one; ``run_node`` takes the
entry's instance (:func:`adopt`) and does not build a node that was told to stop while starting.

No rclpy import here: the entry loads this module first.
"""

from __future__ import annotations

import signal

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopFlag:
    """``set()`` / ``is_set()`` without a lock, for a signal handler: a ``threading.Event``
    takes its condition's lock in ``set()``, and a second signal arriving inside the handler
    runs the handler again in the same thread, which then waits for that lock forever (seen: a
    sim busy in its loop got two SIGTERMs at once and never exited)."""

    def __init__(self):
        self._set = False

    def set(self) -> None:
        self._set = True

    def is_set(self) -> bool:
        return self._set


class StopSignals:
    """SIGINT and SIGTERM as a request to stop (installed in the main thread, which then takes
    them unblocked): the first sets :attr:`requested`, every one is counted in :attr:`count`;
    none raises, none takes a lock."""

    SIGNALS = SIGNALS

    def __init__(self):
        self.requested = StopFlag()
        self.count = 0
        self.install()

    def install(self) -> None:
        """This instance's handler for both signals, then both unblocked in this thread."""
        for s in self.SIGNALS:
            signal.signal(s, self._on_signal)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, self.SIGNALS)

    def ignore(self) -> None:
        """Ignore both from now on, at the OS level: Python's finalisation puts back the default
        action of the signals it handles, so a late second signal would otherwise kill the
        process during its exit."""
        for s in self.SIGNALS:
            signal.signal(s, signal.SIG_IGN)

    def _on_signal(self, signum, _frame) -> None:
        self.count += 1
        self.requested.set()


_entry_signals: StopSignals | None = None


def install_at_entry() -> StopSignals:
    """An executable's first step (system.entry): the stop signals counted from here on, kept
    for the node's run (:func:`adopt`)."""
    global _entry_signals
    _entry_signals = StopSignals()
    return _entry_signals


def adopt() -> StopSignals | None:
    """The stop signals of a node's run: the ones its executable installed at its entry (a
    signal that came during the imports still counts), taken once; else new ones. None when a
    stop came already (both signals then ignored): the caller builds nothing and exits 0."""
    global _entry_signals
    stop, _entry_signals = _entry_signals, None
    if stop is None:
        stop = StopSignals()
    else:
        stop.install()      # again: an import may have put its own handler in between
    if stop.requested.is_set():
        stop.ignore()
        return None
    return stop
