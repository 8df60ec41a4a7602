"""The scenario the sim plays: its ``scenario_file``'s, or without one the robot alone."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.scenario import Scenario, standalone_scenario
from smooth_constraint_control.contract.scenario_file import load_scenario
from smooth_constraint_control.models.robot_model import RobotModel

from .config import SimBridgeConfig


def sim_scenario(cfg: SimBridgeConfig, robot: RobotModel) -> Scenario:
    """The scenario the sim plays for its config ``cfg``: its ``scenario_file``'s, or without one
    the robot alone from ``initial_positions`` (each joint at 0 moved into its limits if none),
    until stopped; ``duration`` > 0 replaces the run length. ConfigError naming the parameter
    for a start of the wrong length or outside the limits, or one given with a scenario (whose
    robot.q0 it is)."""
    if cfg.scenario_file:
        if cfg.initial_positions:
            raise ConfigError("initial_positions: the start is the scenario's robot.q0 "
                              f"({cfg.scenario_file}): leave it unset")
        scenario = load_scenario(cfg.scenario_file, robot)
        return scenario if cfg.duration <= 0.0 else replace(scenario, duration=cfg.duration)
    lim = robot.limits
    if cfg.initial_positions:
        q0 = np.array(cfg.initial_positions, dtype=float)
        if q0.shape != (robot.nv,):
            raise ConfigError(f"initial_positions: {len(q0)} values for the {robot.nv} joints "
                              f"{robot.joint_names}")
        out = [f"{j} = {v}" for j, v, lo, hi in zip(robot.joint_names, q0, lim.q_min, lim.q_max)
               if not lo <= v <= hi]
        if out:
            raise ConfigError(f"initial_positions: outside the joint limits: {', '.join(out)}")
    else:
        q0 = np.clip(np.zeros(robot.nv), lim.q_min, lim.q_max)
    return standalone_scenario(cfg.robot_spec(), q0, duration=cfg.duration, dt=cfg.dt,
                               mpc_step=cfg.mpc_step, preview_horizon=cfg.preview_horizon)
