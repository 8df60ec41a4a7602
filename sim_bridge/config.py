"""Every parameter of the sim_bridge, declared once (``contract.parameters``).

The node's ROS parameters, ``config/sim_bridge.yaml`` and ``docs/parameters.md`` derive from
:class:`SimBridgeConfig`. The robot, the timing, the obstacles and the schedules are the
scenario's (``scenario_file``), which the sim plays; without one the sim simulates the robot of
its own parameters alone, from ``initial_positions``, until stopped (or for ``duration``).
"""

from __future__ import annotations

from dataclasses import dataclass

from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.parameters import parameter
from smooth_constraint_control.contract.robot_config import RobotParameters
from smooth_constraint_control.contract.scenario import DT, MPC_STEP, PREVIEW_HORIZON
from smooth_constraint_control.contract.topics import StartGateConfig

MODES = ("lockstep", "realtime")


@dataclass(frozen=True)
class SimBridgeConfig(StartGateConfig, RobotParameters):
    """The sim_bridge's parameters (the robot's, RobotParameters, first; the MuJoCo world, its
    pace, its watchdog, its start gate)."""

    scenario_file: str = parameter("", "scenario YAML the sim plays (a name in the package's "
                                   "config/ or a path); empty = none: the robot of these "
                                   "parameters alone, from initial_positions, until stopped")
    initial_positions: tuple = parameter([0.0], "without a scenario_file: the start q0 [rad or "
                                         "m], URDF joint order; [0.0] = each joint at 0, moved "
                                         "into its limits", none=True)
    dt: float = parameter(DT, "control and simulation step [s]", min=1e-5, max=1.0,
                          scenario="dt")
    mpc_step: float = parameter(MPC_STEP, "MPC step T [s]: the previews' period", min=1e-4,
                                max=1.0, scenario="mpc_step")
    preview_horizon: float = parameter(PREVIEW_HORIZON, "preview horizon N_T [s]", min=0.04,
                                       max=10.0, scenario="preview_horizon")
    mode: str = parameter("lockstep", "lockstep (wait for each step's command) or realtime "
                          "(1/dt Hz wall clock)", choices=MODES)
    command_timeout: float = parameter(0.5, "wall seconds without a valid command before the "
                                       "watchdog's safe hold engages", min=1e-3, max=60.0,
                                       live=True)
    startup_timeout: float = parameter(0.0, "wall seconds to wait for the peers before step 0 "
                                       "(and, lockstep, for the first command), saying what it "
                                       "waits for; 0 = as long as it takes", min=0.0, max=3600.0)
    real_time_factor: float = parameter(1.0, "realtime mode (and lockstep on the safe hold): sim "
                                        "seconds per wall second", min=0.01, max=100.0, live=True)
    thread_priority: int = parameter(50, "realtime mode: SCHED_FIFO priority (1-99) of the "
                                     "thread of the sim's loop while it runs (in a container "
                                     "also the callbacks it executes), as ros2_control's "
                                     "controller_manager thread_priority; not permitted (no "
                                     "CAP_SYS_NICE or rtprio limit) or one CPU only: a warning "
                                     "and the default scheduler; 0 = the default scheduler",
                                     min=0, max=99)
    middleware_priority: int = parameter(49, "realtime mode, with thread_priority applied: "
                                         "SCHED_FIFO priority (1-99) of the process's middleware "
                                         "threads (those Python did not start: Fast DDS's "
                                         "reception, event and discovery threads) while the loop "
                                         "runs; they deliver the commands the loop takes and hold "
                                         "the locks its publishes need; 0 = left alone",
                                         min=0, max=99)
    cpu_dma_latency: int = parameter(0, "realtime mode: the CPU wake-up latency [us] requested "
                                     "from the kernel's PM QoS (/dev/cpu_dma_latency, as "
                                     "cyclictest does) while the loop runs; 0 = idle CPUs poll "
                                     "instead of halting, so the loop's wake-up never waits for "
                                     "a halted (virtual) CPU; -1 = no request; not permitted "
                                     "(not root): a warning", min=-1, max=2_000_000_000)
    joint_damping: float = parameter(0.0, "viscous damping of every joint in MuJoCo [N m s/rad]",
                                     min=0.0, max=100.0)
    joint_friction: float = parameter(0.0, "Coulomb friction (frictionloss) of every joint in "
                                      "MuJoCo [N m]", min=0.0, max=100.0)
    hold_damping: float = parameter(20.0, "safe hold damping rate D_h [1/s]: tau = g(q) - D_h "
                                    "M(q) qd; needs D_h dt < 1", min=0.0, max=1e4, live=True)
    diagnostics_period: float = parameter(0.1, "sim seconds between diagnostics messages",
                                          min=0.001, max=10.0, live=True)
    markers_rate: float = parameter(30.0, "rate [Hz of sim time] of /robot_markers, the links' "
                                    "collision shapes at their poses for viewers (Foxglove, "
                                    "RViz); 0 = not published", min=0.0, max=1000.0)
    viewer: bool = parameter(False, "open MuJoCo's passive viewer on a copy of the simulated "
                             "world (a window; the launcher's --view); no display, or one that "
                             "cannot be opened: a warning and no window")
    duration: float = parameter(0.0, "run length [sim s] instead of the scenario's; 0 = the "
                                "scenario's (without one: until stopped)", min=0.0, max=1e6)
    command_reuse_steps: int = parameter(5, "realtime mode: a step without a new command "
                                         "applies the last one again, for at most this many "
                                         "steps in a row (a command that came late); then the "
                                         "safe hold until one comes (a controller that lost its "
                                         "CPU: an old torque is not driven on into what moved "
                                         "since); counted as reused_steps / expired_steps, "
                                         "logged", min=0, max=100_000, live=True)
    accept_unlabelled_commands: bool = parameter(False, "take commands without the joints@<stamp> "
                                                 "label (a ros2_control-style forward command "
                                                 "client); false: refused and counted, so no other "
                                                 "participant drives the arm", live=True)
    velocity_guard: float = parameter(1.2, "a joint faster than this fraction of its URDF "
                                      "velocity limit puts the arm on the safe hold until every "
                                      "joint is below it again (the robot's own safety "
                                      "controller; counted, ERROR); 0 = off", min=0.0, max=10.0,
                                      live=True)
    start_gate: tuple = parameter([""], "before step 0 wait until, for each entry 'topic=N', "
                                  "the topic has N matched subscriptions (publishers for the "
                                  "command topic), or for 'topic=node+node' these nodes' "
                                  "endpoints are in the graph and every one there is matched "
                                  "(system.description writes it); not met within "
                                  "startup_timeout: exit 1. [''] = the default peers (a "
                                  "command publisher, /joint_states and preview subscribers), "
                                  "started without after startup_timeout", none=True)

    def check(self) -> None:
        super().check()
        self.check_start_gate()

    def check_step(self, dt: float) -> None:
        """The checks that need the scenario's control step dt."""
        if self.hold_damping * dt >= 1.0:
            raise ConfigError(f"hold_damping = {self.hold_damping} 1/s is unstable at dt = {dt} s "
                              "(needs D_h dt < 1)")
