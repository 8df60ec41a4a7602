"""Compile the nodes' numba kernels into numba's cache beside the installed sources, so that the
first start of a node after an install is as quick as the next.

numba compiles a kernel on its first call and caches it in the ``__pycache__`` folder beside its
source (``cache=True``). In a fresh install that first call is in a node's start-up: ≈ 15 s for
the controller's tick kernels and the smoother's box-QP loop, during which the node is in the ROS
graph without its endpoints. ``setup.py``'s install step (colcon build, ``pip install``) runs this
module once over the installed package instead; the nodes then load the cache (≈ 0.5 s).

    python -m smooth_constraint_control.system.precompile [--urdf PATH]

Exit 0 also where numba is not installed (the nodes then run their NumPy paths); 1 if a kernel
failed to compile, with the reason.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Sequence

from constraint_smoother.solvers import banded_box_qp
from smooth_constraint_control.models.robot_model import load_robot_model
from whole_body_controller.compiled_build import load_kernels
from whole_body_controller.config import ControllerConfig
from whole_body_controller.controller import WholeBodyController


def precompile(urdf: str | None = None) -> list[str]:
    """Compile (or load) every kernel: the smoother's box-QP loop, the controller's tick kernels
    (two ticks of a throwaway controller, :func:`whole_body_controller.compiled_build.warm_up`).
    Returns what was compiled; raises RuntimeError naming what failed."""
    try:
        import numba  # noqa: F401  # lazy: numba is optional; without it nothing is compiled
    except ImportError:
        return []
    if not banded_box_qp.warm_up():
        raise RuntimeError("the smoother's box-QP loop did not compile (see the warning above)")
    if load_kernels() is None:
        raise RuntimeError("whole_body_controller.compiled did not import")
    WholeBodyController(load_robot_model(urdf), ControllerConfig(), compiled=True)
    return ["constraint_smoother.solvers.compiled_box_qp", "whole_body_controller.compiled"]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--urdf", default=None,
                        help="robot of the controller's warm-up ticks (default: the package's)")
    args = parser.parse_args(argv)
    t0 = time.monotonic()
    try:
        done = precompile(args.urdf)
    except Exception as exc:  # noqa: BLE001 - an install step: report, never a traceback
        print(f"precompile: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    if not done:
        print("precompile: numba is not installed: nothing to compile (the NumPy paths run)")
    else:
        print(f"precompile: {', '.join(done)} compiled into numba's cache "
              f"({time.monotonic() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
