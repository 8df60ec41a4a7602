"""The system's nodes composed in one process, on one executor: the rclpy counterpart of a
component container (``launcher --composed``, ``bringup.launch.py composed:=true``).

    python -m smooth_constraint_control.system.container \\
        recorder=gen/recorder.overrides.yaml \\
        constraint_smoother=config/smoother.yaml,gen/constraint_smoother.overrides.yaml ... \\
        sim_bridge=config/sim_bridge.yaml,gen/sim_bridge.overrides.yaml

(``ros2 run smooth_constraint_control system_container ...``.) Each ``NAME=FILE[,FILE...]`` builds node NAME (one of :data:`processes.NODE_MODULE`) with its
own ``--ros-args --params-file`` arguments, exactly as its process would get them, so the nodes,
their names, parameters and topics are those of the three-process system (``ros2 node list``
shows the same four nodes) and a lockstep run computes the same numbers. Messages between them
still go through DDS, but inside one process (no cross-process hop on the 1 ms path).

The run: the sim's loop in the main thread, every node's callbacks executed by one receive loop
while it waits, until sim_bridge finishes (or SIGINT / SIGTERM), then let its last
samples be acknowledged, keep spinning ``settle`` s so the others take them, and destroy the
nodes: the controller, the smoother, then the recorder after its drain (the bag complete).
Exit code: the sim's (0 at the scenario's end), 0 after a stop signal, 1 for a start-up error or
a node whose callback raised (the traceback on stderr, as the node's own process would print).
"""

from __future__ import annotations

import importlib
import sys
import time
import traceback
from typing import Sequence

import rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from smooth_constraint_control.node_support.lifecycle import (STARTUP_ERRORS, CallerSpin,
                                                              StopSignals, startup_failure,
                                                              wait_for_acks)
from smooth_constraint_control.node_support.stop_signals import adopt

from smooth_constraint_control.node_support.receive_loop import ReceiveLoop

from .processes import END_SETTLE, NODE_MODULE, node_ros_arguments

#: node name -> the class its module's ``main`` runs
NODE_CLASS = {"whole_body_controller": "WholeBodyControllerNode",
              "constraint_smoother": "ConstraintSmootherNode",
              "sim_bridge": "SimBridgeNode",
              "recorder": "Recorder"}
#: destroyed in this order after the sim (the recorder last: it drains, then closes the bag)
STOP_ORDER = ("whole_body_controller", "constraint_smoother", "recorder")


def parse_nodes(items: Sequence[str]) -> list[tuple[str, list[str]]]:
    """``["NAME=FILE,FILE", ...]`` -> [(NAME, [FILE, ...])]; a ValueError names a bad item."""
    out = []
    for item in items:
        name, _, files = item.partition("=")
        if name not in NODE_CLASS:
            raise ValueError(f"{item!r}: expected NAME=FILE[,FILE...] with NAME one of "
                             f"{sorted(NODE_CLASS)}")
        if name in (n for n, _ in out):
            raise ValueError(f"node {name} given twice")
        out.append((name, [f for f in files.split(",") if f]))
    if "sim_bridge" not in (n for n, _ in out):
        raise ValueError("no sim_bridge: the container runs until the sim's end")
    return out


def build(name: str, files: Sequence[str], context) -> Node:
    cls = getattr(importlib.import_module(NODE_MODULE[name]), NODE_CLASS[name])
    own = {"own_thread": False} if name == "sim_bridge" else {}   # its loop: Container.run
    return cls(context=context, cli_args=node_ros_arguments(name, files),
               use_global_arguments=False, **own)


class Container:
    """The composed nodes and their one receive loop (node_support.receive_loop)."""

    def __init__(self, specs: Sequence[tuple[str, Sequence[str]]], context):
        self.nodes: dict[str, Node] = {}
        self.loop: ReceiveLoop | None = None
        try:
            for name, files in specs:   # the sim's loop starts in run(), in this thread
                self.nodes[name] = build(name, files, context)
            self.loop = ReceiveLoop(list(self.nodes.values()))
        except BaseException:
            self.destroy()
            raise

    @property
    def sim(self):
        return self.nodes["sim_bridge"]

    def spin(self, stop: StopSignals, until=lambda: False, timeout: float = 0.1) -> None:
        ctx = self.sim.context
        while not stop.requested.is_set() and ctx.ok() and not until():
            self.loop.spin_once(timeout)

    def run(self, stop: StopSignals, settle: float = END_SETTLE) -> int:
        """The sim's loop in this thread, the callbacks of every node executed while it waits
        (sim_bridge's ``run_here``: no second thread on the 1 ms path); then the end of the run."""
        spin = CallerSpin(self.loop, stop, self.sim.context, self.sim.stop_loop)
        self.sim.run_here(spin)
        spin.reraise()
        if stop.requested.is_set():
            return 0
        if not wait_for_acks(self.sim):
            self.sim.get_logger().warning("not every subscriber acknowledged the last samples")
        end = time.monotonic() + settle
        self.spin(stop, until=lambda: time.monotonic() > end, timeout=0.02)
        return self.sim.exit_code

    def destroy(self, stop: StopSignals | None = None) -> None:
        """The sim's loop stopped first; the others' last samples acknowledged, the recorder's
        drain; then the nodes destroyed (the sim, STOP_ORDER: the recorder last, closing the bag)."""
        order = [n for n in ("sim_bridge", *STOP_ORDER) if n in self.nodes]
        sim = self.nodes.get("sim_bridge")
        if sim is not None:
            sim.stop_loop()
        for name in order:
            node = self.nodes[name]
            try:
                if name == "recorder" and self.loop is not None:
                    node.drain(self.loop.spin_once, stop=lambda: stop is not None and stop.count > 1)
                elif name != "sim_bridge" and node.context.ok():
                    wait_for_acks(node, timeout=2.0)
            except Exception as exc:  # noqa: BLE001 - reported; the others are still destroyed
                print(f"container: stopping {name}: {type(exc).__name__}: {exc}", file=sys.stderr)
        if self.loop is not None:
            self.loop.close()
            self.loop = None
        for name in order:
            try:
                self.nodes.pop(name).destroy_node()
            except Exception as exc:  # noqa: BLE001 - reported; the others are still destroyed
                print(f"container: clean-up of {name}: {type(exc).__name__}: {exc}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--ros-args" in argv:   # what a launch_ros Node action appends: the nodes get their own
        argv = argv[:argv.index("--ros-args")]
    try:
        specs = parse_nodes(argv)
    except ValueError as exc:
        return startup_failure("container", exc)
    stop = adopt()      # the executable's entry's (node_support.stop_signals)
    if stop is None:    # stopped while it was starting
        return 0
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    container = None
    code = 0
    try:
        container = Container(specs, rclpy.get_default_context())
        code = container.run(stop)
    except STARTUP_ERRORS as exc:
        code = startup_failure("container", exc) if container is None else 1
        if container is not None:
            traceback.print_exc()
    except KeyboardInterrupt:
        code = 0
    except Exception:  # noqa: BLE001 - a node's callback raised: its traceback, exit 1
        traceback.print_exc()
        code = 1
    finally:
        if container is not None:
            container.destroy(stop)
        rclpy.try_shutdown()
        stop.ignore()
    return code


if __name__ == "__main__":
    sys.exit(main())
