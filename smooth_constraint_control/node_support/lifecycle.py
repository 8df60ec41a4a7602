"""How every node of the package starts and stops: ``main()`` (:func:`run_node`), the stop signals
(:class:`StopSignals`) and the delivery of a stopping node's last samples (:func:`wait_for_acks`).

A start-up error (a bad parameter, a missing file, a scenario that disagrees) is one line on
stderr and exit code 1, not a traceback. SIGINT and SIGTERM ask the node to stop: it leaves its
spin, destroys itself while its context is still valid (so no callback meets a dead context) and
exits 0; a second signal (a terminal's Ctrl-C plus the one ``ros2 launch`` forwards arrive tens of
milliseconds apart) is ignored, so the clean-up is never cut short by an exception.
"""

from __future__ import annotations

import sys
import time
from typing import Callable, Sequence

import rclpy
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from smooth_constraint_control.contract.errors import ConfigError, ModelError

from .realtime import RealtimePriority
from .receive_loop import ReceiveLoop
from .stop_signals import StopSignals, adopt

RCLError = _rclpy.RCLError

#: what a node's construction raises for bad input: reported in one line, exit code 1
STARTUP_ERRORS = (ConfigError, ModelError, ParameterException, FileNotFoundError)

#: [s] at most this long, in all, for the last samples of a stopping node to be acknowledged
#: (a recorder on a loaded machine can lag by seconds; a caught-up one acknowledges at once)
ACK_TIMEOUT = 10.0


def wait_for_acks(node: Node, timeout: float = ACK_TIMEOUT) -> bool:
    """Let every publisher's samples reach their (reliable) subscribers before the node goes.

    A DDS writer destroyed with samples not yet acknowledged drops them: a node that exits right
    after its last publish (sim_bridge at the scenario's end, while the recorder is still behind)
    would leave the bag short of the run's last messages.
    True if all were acknowledged within ``timeout`` (in all); best-effort ones count as done."""
    if not node.context.ok():
        return False
    deadline = time.monotonic() + timeout
    done = True
    for pub in list(node.publishers):
        left = max(deadline - time.monotonic(), 0.0)
        try:
            done &= bool(pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))))
        except Exception:  # noqa: BLE001 - a publisher already gone: nothing left to deliver
            done = False
    return done


def startup_failure(name: str, exc: BaseException) -> int:
    """Print a start-up error as one line on stderr; the exit code (1)."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    print(f"{name}: cannot start: {text}", file=sys.stderr)
    return 1


def spin_until_stopped(node: Node, stop: StopSignals, until: Callable[[], bool] = lambda: False,
                       loop: ReceiveLoop | None = None) -> int:
    """Execute the node's callbacks (a :class:`ReceiveLoop`: its messages and timers at once, its
    services every ``SLOW_PERIOD``) until a stop signal, the end of its context or ``until()``."""
    own = loop is None
    loop = ReceiveLoop([node]) if own else loop
    try:
        while not stop.requested.is_set() and node.context.ok() and not until():
            loop.spin_once(0.1)
    finally:
        if own:
            loop.close()
    return 0


def prioritised_spin(priority_of: Callable[[Node], int],
                     body: Callable[[Node, StopSignals], int] | None = None):
    """A ``spin`` for :func:`run_node`: ``body`` (None: :func:`spin_until_stopped`, looked up
    when it spins) with the node's thread and its process's middleware threads under SCHED_FIFO
    ``priority_of(node)`` (0: the default scheduler; refused or one CPU: a warning,
    node_support.realtime)."""
    def spin(node: Node, stop: StopSignals) -> int:
        priority = priority_of(node)
        with RealtimePriority(priority, node.get_logger(), middleware=priority):
            return (body or spin_until_stopped)(node, stop)
    return spin


class CallerSpin:
    """``spin(timeout)`` for a loop that runs in the caller's thread and executes the callbacks
    while it waits (``SimBridgeNode.run_here``): one pass of ``loop`` (every node it spins);
    ``end_loop()`` once a stop signal came, the context is shut down or a callback raised (kept,
    and raised again by :meth:`reraise` after the loop: the traceback and exit code of a failed
    callback, as from an executor's spin)."""

    def __init__(self, loop: ReceiveLoop, stop: StopSignals, context, end_loop: Callable[[], None]):
        self.loop, self.stop, self.context, self.end_loop = loop, stop, context, end_loop
        self.failure: BaseException | None = None

    def __call__(self, timeout: float) -> None:
        if self.failure is not None or self.stop.requested.is_set() or not self.context.ok():
            self.end_loop()
            return
        try:
            self.loop.spin_once(timeout)
        except BaseException as exc:  # noqa: BLE001 - raised again by reraise()
            self.failure = exc
            self.end_loop()

    def reraise(self) -> None:
        if self.failure is not None:
            raise self.failure


def _destroy(node: Node, name: str) -> None:
    try:
        node.destroy_node()
    except Exception as exc:  # noqa: BLE001 - reported; the process still exits cleanly
        print(f"{name}: clean-up: {type(exc).__name__}: {exc}", file=sys.stderr)


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None, name: str = "node",
             spin: Callable[[Node, StopSignals], int] = spin_until_stopped) -> int:
    """rclpy.init, build the node, ``spin`` it (default: until a stop signal), clean up; return
    the exit code (``spin``'s; 0 after a stop signal; 1 for a start-up error, also for ROS
    arguments rcl cannot parse). The stop signals are the executable's entry's if it installed
    them (node_support.stop_signals): a node told to stop while it was starting is not built."""
    stop = adopt()
    if stop is None:        # stopped while it was starting
        return 0
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:     # e.g. "-p name:=" (an empty value is written -p name:="''")
        text = str(exc).replace("failed to initialize rcl: ", "").split(", at /")[0]
        return startup_failure(name, RuntimeError(
            f"the ROS arguments: {text} (an empty string is written -p NAME:=\"''\", an empty "
            "list -p NAME:=\"['']\")"))
    node = None
    code = 0
    try:
        node = factory()
        code = spin(node, stop)
    except STARTUP_ERRORS as exc:
        if node is not None:
            raise
        code = startup_failure(name, exc)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            _destroy(node, name)
        rclpy.try_shutdown()
        stop.ignore()
    return code
