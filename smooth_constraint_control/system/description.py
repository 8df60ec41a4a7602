"""The system a run brings up, described once: its nodes, each one's parameters, the sim's
start gate and the environment of each node's process. The pip launcher (``launcher.py``) starts it as processes, ``launch/bringup.launch.py``
as launch_ros ``Node`` actions; both from :func:`describe`, so they cannot drift apart
(``test/test_launch_file.py`` runs the launch file against the launcher's description).

The start gate (sim_bridge ``start_gate``): for every topic the sim publishes, the nodes of this
system that subscribe to it, and for its command topic the node that publishes it; the sim's
step 0 waits until each of them is in the graph and every subscription (publisher) there is
matched. The smoother's ``start_gate`` does the same for its smoothed topics before its first
answer (the controller and the recorder subscribe to them). It is written from :data:`SUBSCRIBES` (what each node subscribes to, DESIGN.md's topic
table), so it needs no look at the graph before the sim starts: a launch file can pass it too.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from smooth_constraint_control.contract import topics
from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.scenario import Scenario
from smooth_constraint_control.recording.config import RecorderConfig

from .processes import CONTAINER, NODE_MODULE
from .run_config import NODE_CONFIG, node_overrides, parse_value, scenario_for_run

SIM = "sim_bridge"
RECORDER = "recorder"
SMOOTHER = "constraint_smoother"
#: The topics each node subscribes to (use_sim_time adds /clock).
SUBSCRIBES = {
    RECORDER: frozenset(topics.RECORDED_TOPICS),
    SMOOTHER: frozenset({topics.CLOCK, topics.FORCE_LIMIT_PREVIEW, topics.OBSTACLE_PREVIEW}),
    "whole_body_controller": frozenset({topics.CLOCK, topics.JOINT_STATES, topics.CONTACT_WRENCH,
                                        topics.SMOOTHED_OBSTACLES, topics.SMOOTHED_OBSTACLE_RADII,
                                        topics.SMOOTHED_FORCE_LIMITS}),
    SIM: frozenset({topics.EFFORT_COMMANDS}),
}
#: What the sim publishes, and the topic whose publisher drives it.
SIM_PUBLISHES = (topics.CLOCK, topics.JOINT_STATES, topics.CONTACT_WRENCH,
                 topics.FORCE_LIMIT_PREVIEW, topics.OBSTACLE_PREVIEW, topics.SIM_DIAGNOSTICS,
                 topics.ROBOT_MARKERS)
COMMANDER = {topics.EFFORT_COMMANDS: "whole_body_controller"}
#: What the smoother publishes: its first answer waits for these topics' readers
SMOOTHER_PUBLISHES = (topics.SMOOTHED_FORCE_LIMITS, topics.SMOOTHED_OBSTACLES,
                      topics.SMOOTHED_OBSTACLE_RADII)
#: What the controller publishes: its first command waits for these topics' readers
CONTROLLER_PUBLISHES = (topics.EFFORT_COMMANDS, topics.CONTROLLER_DIAGNOSTICS)
#: The environment of the sim's process in real-time mode (each variable unless the user set
#: it, ``dds.unless_set``): Fast DDS sends the sim's samples from its own thread, the loop only
#: hands them over. Published from the loop's thread (rmw_fastrtps' default, SYNCHRONOUS) the
#: step's messages took 130 µs of each period (median; p99 0.6 ms), and a slow publish was in
#: three quarters of the overrun periods; three interleaved triples of 10 s real-time E2 runs:
#: 0.69 / 1.57 / 1.06 % of the steps overran, 0.42 / 0.31 / 0.28 % with this. Lockstep keeps
#: the default: there each message is awaited, a hand-over to another
#: thread is only latency. Its own process only (``SystemDescription.environment``).
REALTIME_SIM_ENV = {"RMW_FASTRTPS_PUBLICATION_MODE": "ASYNCHRONOUS"}


@dataclass(frozen=True)
class NodeSpec:
    """One node of the system: ``python -m module`` (or the console script ``name``) with
    ``--params-file`` of ``config/<config>`` (if any) and then ``parameters``."""

    name: str
    config: str | None
    parameters: dict[str, Any] = field(default_factory=dict)
    env: dict[str, str] = field(default_factory=dict)     # of its process, unless the user set it

    @property
    def module(self) -> str:
        return NODE_MODULE[self.name]


@dataclass(frozen=True)
class SystemDescription:
    scenario: Scenario
    mode: str
    nodes: tuple[NodeSpec, ...]     # in start order, the sim last

    @property
    def bag(self) -> Path | None:
        names = self.names
        return Path(self.node(RECORDER).parameters["output"]) if RECORDER in names else None

    def node(self, name: str) -> NodeSpec:
        return next(n for n in self.nodes if n.name == name)

    def environment(self, group: "ProcessGroup") -> dict[str, str]:
        """The variables ``group``'s process adds to the run's environment (unless the user set
        them): a node's ``env`` in its own process; none in the container, where the sim's
        samples to the other nodes stay in the process (ASYNCHRONOUS there: 13.0 / 11.8 / 9.8 %
        of the steps overran in three 3 s real-time runs, 5.3 / 9.7 / 10.2 % without)."""
        return {} if group.composed else dict(self.node(group.name).env)

    @property
    def names(self) -> list[str]:
        return [n.name for n in self.nodes]

    @property
    def overrides(self) -> dict[str, dict[str, Any]]:
        """{node: parameters} of the three nodes of run_config (the recorder's aside)."""
        return {n.name: n.parameters for n in self.nodes if n.name in NODE_CONFIG}


#: How a run's nodes are grouped into processes (launcher ``--layout``, launch ``layout:=``).
LAYOUTS = {
    "processes": "one process per node",
    "composed": "every node in one process (system_container), on one executor: the fastest "
                "lockstep",
}


@dataclass(frozen=True)
class ProcessGroup:
    """One process of a run: ``nodes`` (in start order), run by the node's own executable when
    it is one, else by the container (named :data:`~.processes.CONTAINER`)."""

    name: str
    nodes: tuple[str, ...]

    @property
    def composed(self) -> bool:
        return self.name == CONTAINER


def resolve_layout(layout: str = "processes", composed: bool = False) -> str:
    """The layout of a run given ``layout`` and the older ``composed`` switch (the same as
    ``layout="composed"``); both naming different layouts is a ConfigError."""
    if composed and layout not in ("processes", "composed"):
        raise ConfigError(f"composed and layout {layout!r}: choose one")
    return "composed" if composed else layout


def process_groups(names: Sequence[str], layout: str = "processes") -> list[ProcessGroup]:
    """The processes of a system of ``names`` (start order, the sim last) in ``layout``
    (:data:`LAYOUTS`), in start order: the sim's process last."""
    if layout not in LAYOUTS:
        raise ConfigError(f"layout {layout!r}: use one of {sorted(LAYOUTS)}")
    if layout == "processes":
        return [ProcessGroup(n, (n,)) for n in names]
    return [ProcessGroup(CONTAINER, tuple(names))]


def readers_gate(nodes: Sequence[str], published: Sequence[str]) -> list[str]:
    """'topic=node+node' for each of the ``published`` topics the ``nodes`` subscribe to
    (topics relative, so a namespace moves them)."""
    entries = []
    for topic in published:
        wanted = sorted(n for n in nodes if topic in SUBSCRIBES.get(n, ()))
        if wanted:
            entries.append(f"{topics.relative(topic)}={'+'.join(wanted)}")
    return entries


def start_gate(nodes: Sequence[str]) -> list[str]:
    """The sim's ``start_gate`` entries for a system of ``nodes``: its topics' readers
    (:func:`readers_gate`) and its command topic's publisher."""
    entries = readers_gate(nodes, SIM_PUBLISHES)
    for topic, node in COMMANDER.items():
        if node in nodes:
            entries.append(f"{topics.relative(topic)}={node}")
    return entries


#: the recorder's ``thread_priority`` in real-time mode (unless given): SCHED_FIFO 1 with the
#: smoother, below the sim (50) and the controller (40); beside three CPU hogs at its default
#: scheduler it missed half the states of a run
REALTIME_RECORDER_PRIORITY = 1


def recorder_parameters(bag: str | Path, params: Sequence[str] = (),
                        mode: str = "lockstep") -> dict[str, Any]:
    """The recorder's parameters: ``output``, sim time, in real-time mode its SCHED_FIFO
    priority, and ``name:=value`` items (checked against its config; ``output`` is the bag's)."""
    out: dict[str, Any] = {"thread_priority": REALTIME_RECORDER_PRIORITY} \
        if mode == "realtime" else {}
    known = {s.name: s for s in RecorderConfig.specs()}
    for item in params:
        name, sep, raw = item.partition(":=")
        spec = known.get(name)
        if not sep or spec is None or name == "output":
            raise ConfigError(f"recorder parameter {item!r}: expected NAME:=VALUE with NAME one "
                              f"of {sorted(set(known) - {'output'})}")
        out[name] = spec.encode(spec.check(parse_value(raw, f"recorder parameter {item!r}"),
                                           "recorder: "))
    return {"output": str(bag), "use_sim_time": True, **out}


def describe(scenario_file: str | Path | Scenario, *, method: str | None = None,
             sets: dict[str, dict[str, Any]] | None = None, duration: float | None = None,
             mode: str = "lockstep", bag: str | Path | None = None,
             recorder_params: Sequence[str] = ()) -> SystemDescription:
    """The nodes of one run: the recorder (with ``bag``), the smoother, the controller and the
    sim, each with its config file and the run's overrides (run_config), the sim with the gate.
    ConfigError before anything starts for a bad input, ``bag`` naming a folder that exists
    among them (both launchers describe the run first)."""
    if bag and Path(bag).exists():
        raise ConfigError(f"bag {bag}: the bag folder exists already (a run never writes into "
                          "one): name another or remove it")
    scenario = scenario_for_run(scenario_file, duration)
    over = node_overrides(scenario, sets or {}, method, duration=duration, mode=mode)
    nodes = []
    if bag:
        nodes.append(NodeSpec(RECORDER, None, recorder_parameters(bag, recorder_params, mode)))
    elif recorder_params:
        raise ConfigError("recorder parameters without a bag: there is no recorder")
    names = [n.name for n in nodes] + [SMOOTHER, "whole_body_controller", SIM]
    for name in (SMOOTHER, "whole_body_controller"):
        published = SMOOTHER_PUBLISHES if name == SMOOTHER else CONTROLLER_PUBLISHES
        extra = {"start_gate": readers_gate(names, published)}
        nodes.append(NodeSpec(name, NODE_CONFIG[name], {**over[name], "use_sim_time": True, **extra}))
    gate = start_gate(names)
    nodes.append(NodeSpec(SIM, NODE_CONFIG[SIM], {**over[SIM], "start_gate": gate},
                          dict(REALTIME_SIM_ENV) if mode == "realtime" else {}))
    return SystemDescription(scenario, mode, tuple(nodes))
