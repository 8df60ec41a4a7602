"""What a complete lockstep bag holds, and what a recorded run misses (the launcher's check)."""

from __future__ import annotations

from pathlib import Path

from smooth_constraint_control.contract import topics
from smooth_constraint_control.contract.scenario import Scenario
from smooth_constraint_control.recording.metadata import read_metadata_yaml


def bag_problems(bag: Path, scenario: Scenario) -> list[str]:
    """What a complete lockstep bag misses: per-step and per-MPC-step message counts."""
    if not Path(bag).exists():      # the recorder keeps no bag without a message
        return [f"{bag}: no bag: the recorder received no message"]
    try:
        info = read_metadata_yaml(bag)
    except Exception as exc:  # noqa: BLE001 - reported as a problem of the run
        return [f"{bag}: no readable metadata.yaml ({exc})"]
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in info["topics_with_message_count"]}
    n = scenario.n_steps
    mpc = -(-n // scenario.mpc_every)
    want = {topics.CLOCK: n + 1, topics.JOINT_STATES: n + 1, topics.CONTACT_WRENCH: n + 1,
            topics.OBSTACLE_PREVIEW: mpc, topics.FORCE_LIMIT_PREVIEW: mpc,
            topics.EFFORT_COMMANDS: n}
    if scenario.obstacle_ids:
        want[topics.SMOOTHED_OBSTACLES] = mpc
    if scenario.force_bound_ids:
        want[topics.SMOOTHED_FORCE_LIMITS] = mpc
    return [f"bag incomplete: {topic} has {counts.get(topic, 0)} messages, expected "
            f"{'at least ' if topic == topics.EFFORT_COMMANDS else ''}{n_want}"
            for topic, n_want in want.items()
            if counts.get(topic, 0) < n_want
            or (counts.get(topic, 0) != n_want and topic != topics.EFFORT_COMMANDS)]
