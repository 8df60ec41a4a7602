"""How every node of the package starts and stops: ``main()`` (:func:`run_node`) and the delivery
of a stopping node's last samples (:func:`wait_for_acks`).

A start-up error (a bad parameter, a missing file, a scenario that disagrees) is one line on
stderr and exit code 1, not a traceback.
"""

from __future__ import annotations

import sys
import time
from typing import Callable, Sequence

import rclpy
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from smooth_constraint_control.contract.errors import ConfigError, ModelError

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


def _spin(node: Node) -> int:
    rclpy.spin(node)
    return 0


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None, name: str = "node",
             spin: Callable[[Node], int] = _spin) -> int:
    """rclpy.init, build the node, ``spin`` it (default: until Ctrl-C / shutdown), clean up;
    return the exit code (``spin``'s, 1 for a start-up error)."""
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = factory()
        code = spin(node)
    except STARTUP_ERRORS as exc:
        if node is not None:
            raise
        code = startup_failure(name, exc)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
