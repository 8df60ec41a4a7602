"""OSQP and Ctrl-C: OSQP catches SIGINT during a solve and returns the status OSQP_SIGINT, so
Python never sees the KeyboardInterrupt (a Ctrl-C of ``experiments --in-process`` that lands in a
solve was lost: the job ran on). Every OSQP call site passes its status through here."""

from __future__ import annotations

import osqp

_SIGINT = int(osqp.SolverStatus.OSQP_SIGINT)


def raise_if_interrupted(status_val) -> None:
    """KeyboardInterrupt if OSQP stopped because of a Ctrl-C (the interrupt it swallowed)."""
    if int(status_val) == _SIGINT:
        raise KeyboardInterrupt("OSQP solve interrupted (SIGINT)")
