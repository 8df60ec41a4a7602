"""Every parameter of the sim_bridge, declared once (``contract.parameters``).

The node's ROS parameters, ``config/sim_bridge.yaml`` and ``docs/parameters.md`` derive from
:class:`SimBridgeConfig`. The timing, the obstacles and the schedules are the scenario's
(``scenario_file``), which the sim plays.
"""

from __future__ import annotations

from dataclasses import dataclass

from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.parameters import NodeConfig, parameter
from smooth_constraint_control.contract.scenario import DEFAULT_SCENARIO

MODES = ("lockstep", "realtime")


def parse_wait_subscribers(entries) -> dict[str, int]:
    """``["/clock=3", "/joint_states=2"]`` -> {"/clock": 3, "/joint_states": 2}; ``[""]`` -> {}."""
    out = {}
    for entry in entries:
        if entry == "":
            continue
        topic, sep, count = str(entry).rpartition("=")
        if not sep or not topic.startswith("/") or not count.isdigit():
            raise ConfigError(f"wait_subscribers entry {entry!r}: expected '/topic=N'")
        out[topic] = int(count)
    return out


@dataclass(frozen=True)
class SimBridgeConfig(NodeConfig):
    """The sim_bridge's parameters (the MuJoCo world, its pace, its watchdog, its start gate)."""

    robot_description_file: str = parameter("", "URDF path; empty = the package's KUKA LWR 4+")
    scenario_file: str = parameter(DEFAULT_SCENARIO, "scenario YAML: a name in the package's "
                                   "config/ or a path")
    mode: str = parameter("lockstep", "lockstep (wait for each step's command) or realtime "
                          "(1/dt Hz wall clock)", choices=MODES)
    command_timeout: float = parameter(0.5, "wall seconds without a valid command before the "
                                       "watchdog's safe hold engages", min=1e-3, max=60.0,
                                       live=True)
    startup_timeout: float = parameter(30.0, "wall seconds to wait for the peers before step 0 "
                                       "(and, lockstep, for the first command)", min=0.0,
                                       max=3600.0)
    real_time_factor: float = parameter(1.0, "realtime mode (and lockstep on the safe hold): sim "
                                        "seconds per wall second", min=0.01, max=100.0, live=True)
    joint_damping: float = parameter(0.0, "viscous damping of every joint in MuJoCo [N m s/rad]",
                                     min=0.0, max=100.0)
    joint_friction: float = parameter(0.0, "Coulomb friction (frictionloss) of every joint in "
                                      "MuJoCo [N m]", min=0.0, max=100.0)
    hold_damping: float = parameter(20.0, "safe hold damping rate D_h [1/s]: tau = g(q) - D_h "
                                    "M(q) qd; needs D_h dt < 1", min=0.0, max=1e4, live=True)
    diagnostics_period: float = parameter(0.1, "sim seconds between diagnostics messages",
                                          min=0.001, max=10.0, live=True)
    duration: float = parameter(0.0, "run length [sim s] instead of the scenario's; 0 = the "
                                "scenario's", min=0.0, max=1e6)
    accept_unlabelled_commands: bool = parameter(False, "take commands without the joints@<stamp> "
                                                 "label (a ros2_control-style forward command "
                                                 "client); false: refused and counted, so no other "
                                                 "participant drives the arm", live=True)
    velocity_guard: float = parameter(1.2, "a joint faster than this fraction of its URDF "
                                      "velocity limit puts the arm on the safe hold until every "
                                      "joint is below it again (the robot's own safety "
                                      "controller; counted, ERROR); 0 = off", min=0.0, max=10.0,
                                      live=True)
    wait_subscribers: tuple = parameter([""], "before step 0 also wait until these own topics "
                                        "have at least N matched subscriptions, entries "
                                        "'topic=N' (the launcher's start gate); [''] = none",
                                        none=True)

    def check(self) -> None:
        parse_wait_subscribers(self.wait_subscribers)

    def check_step(self, dt: float) -> None:
        """The checks that need the scenario's control step dt."""
        if self.hold_damping * dt >= 1.0:
            raise ConfigError(f"hold_damping = {self.hold_damping} 1/s is unstable at dt = {dt} s "
                              "(needs D_h dt < 1)")

    @property
    def subscriber_gate(self) -> dict[str, int]:
        return parse_wait_subscribers(self.wait_subscribers)
