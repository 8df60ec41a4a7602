"""Replay of the golden bags (test/golden/, made by the system: scripts/make_golden_bags.py) into
live nodes, in the lockstep order of docs/lockstep_protocol.md, with the recorded bytes:

(a) the previews into a fresh ``constraint_smoother`` -> its smoothed topics equal the recorded
    ones, message for message;
(b) /clock, /joint_states, /contact_wrench and the smoothed topics into a fresh
    ``whole_body_controller`` (lockstep) -> one command per state, labelled with its stamp, equal
    to the recorded command (to 1e-9 N m; measured: bit-identical);
(c) the bag read with rosbags and with mcap + mcap_ros2 gives the same messages and the same
    metrics.

A failure of (a)/(b) after an intended change of a node's numbers means: regenerate the golden
bags (test/golden/README.md)."""

from __future__ import annotations

import collections
import math

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock

from smooth_constraint_control.recording import metadata, readers
from smooth_constraint_control.contract import topics as contract
from smooth_constraint_control.contract.bound_msgs import time_to_msg
from smooth_constraint_control.contract.command_msgs import command_from_msg
from smooth_constraint_control.study.metrics import torque_metrics
from smooth_constraint_control.system.run_config import scenario_for_run
from system_support import (GOLDEN, NS, Participant, commands_by_stamp, golden_manifest, node_cmd,
                            stamp_ns)

NAMES = sorted(golden_manifest())
PREVIEWS = (contract.FORCE_LIMIT_PREVIEW, contract.OBSTACLE_PREVIEW)
SMOOTHED = (contract.SMOOTHED_FORCE_LIMITS, contract.SMOOTHED_OBSTACLES,
            contract.SMOOTHED_OBSTACLE_RADII)
#: the test is the only reader of the node's answers: its first answer waits for nobody else
NO_GATE = ("start_gate:=['']",)


def _by_stamp(bag, topic_list):
    """{topic: {header stamp [ns]: [raw bytes, ...]}} for the topics of the bag among ``topic_list``."""
    out = {}
    for raw in readers.iter_raw(bag, [t for t in topic_list if t in readers.bag_topics(bag)]):
        msg = deserialize_message(raw.data, contract.message_class(raw.type_name))
        out.setdefault(raw.topic, collections.defaultdict(list))[stamp_ns(msg.header.stamp)].append(raw.data)
    return out


def _clock(t_ns: int) -> Clock:
    return Clock(clock=time_to_msg(t_ns / NS))


def _numbers(value, path=""):
    """Flatten a plain message into {path: number}, strings kept as they are (structure check)."""
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            out.update(_numbers(v, f"{path}.{k}"))
        return out
    if isinstance(value, (list, tuple)):
        out = {f"{path}#len": len(value)}
        for i, v in enumerate(value):
            out.update(_numbers(v, f"{path}[{i}]"))
        return out
    return {path: value}


def max_difference(type_name: str, got: bytes, want: bytes) -> float:
    """Max |difference| of the numbers of two serialized messages (same structure, same texts);
    0 for the same bytes (the usual case: the replay is bit-identical)."""
    if bytes(got) == bytes(want):
        return 0.0
    cls = contract.message_class(type_name)
    a = _numbers(readers.to_plain(deserialize_message(got, cls)))
    b = _numbers(readers.to_plain(deserialize_message(want, cls)))
    assert a.keys() == b.keys()
    worst = 0.0
    for k, va in a.items():
        vb = b[k]
        if isinstance(va, float) or isinstance(vb, float):
            assert math.isfinite(va) and math.isfinite(vb), k
            worst = max(worst, abs(va - vb))
        else:
            assert va == vb, k
    return worst


@pytest.fixture
def participant():
    p = Participant()
    yield p
    p.close()


@pytest.mark.parametrize("name", NAMES)
def test_smoother_replay_gives_the_recorded_smoothed_topics(name, spawn, tmp_path, participant):
    spec, bag = golden_manifest()[name], GOLDEN / name
    previews, smoothed = _by_stamp(bag, PREVIEWS), _by_stamp(bag, SMOOTHED)
    assert smoothed, "the golden bag has no smoothed topic"
    stamps = sorted({t for by in previews.values() for t in by})
    p = participant
    for topic in smoothed:
        p.listen(topic, raw=True)
    spawn(node_cmd("constraint_smoother", spec["scenario"], tmp_path, method=spec["method"],
                   duration=spec["duration"], params=NO_GATE))
    assert p.wait_matched({contract.CLOCK: 1, **{t: 1 for t in previews}},
                          {t: 1 for t in smoothed}), "constraint_smoother not discovered"
    p.wait(lambda: False, 0.5)  # the smoother's side of the matching too
    for t in stamps:  # one MPC step at a time, as the sim does: /clock, then the previews
        p.publisher(contract.CLOCK).publish(_clock(t))
        for topic, by in previews.items():
            for data in by.get(t, []):
                p.publisher(topic).publish(data)
        want = {topic: sum(len(by[s]) for s in stamps if s <= t and s in by)
                for topic, by in smoothed.items()}
        assert p.wait(lambda: all(len(p.got[k]) >= n for k, n in want.items()), 20.0), \
            f"no smoothed output for the preview at {t / NS:.3f} s"
    types = readers.bag_topics(bag)
    for topic, by in smoothed.items():
        want = [d for t in stamps for d in by.get(t, [])]
        got = p.got[topic]
        assert len(got) == len(want), topic
        worst = max(max_difference(types[topic], g, w) for g, w in zip(got, want))
        print(f"\n{name} {topic}: {len(got)} messages, max |difference| {worst:.3e}")
        assert worst <= 1e-9, topic


@pytest.mark.parametrize("name", NAMES)
def test_controller_replay_gives_the_recorded_commands(name, spawn, tmp_path, participant):
    spec, bag = golden_manifest()[name], GOLDEN / name
    scenario = scenario_for_run(spec["scenario"], spec["duration"])
    n, every, dt_ns = scenario.n_steps, scenario.mpc_every, scenario.dt_ns
    inputs = _by_stamp(bag, (contract.JOINT_STATES, contract.CONTACT_WRENCH, *SMOOTHED))
    recorded = commands_by_stamp(readers.read_mcap(bag)[contract.EFFORT_COMMANDS])
    smoothed = [t for t in SMOOTHED if t in inputs]
    p = participant
    p.listen(contract.EFFORT_COMMANDS)
    spawn(node_cmd("whole_body_controller", spec["scenario"], tmp_path, method=spec["method"],
                   duration=spec["duration"], params=NO_GATE))
    assert p.wait_matched({contract.CLOCK: 1, contract.JOINT_STATES: 1, contract.CONTACT_WRENCH: 1,
                           **{t: 1 for t in smoothed}}, {contract.EFFORT_COMMANDS: 1}), \
        "whole_body_controller not discovered"
    p.wait(lambda: False, 0.5)
    for m in range(0, n, every):  # one MPC window at a time: its smoothed bounds, then its ticks
        for topic in smoothed:
            for data in inputs[topic].get(m * dt_ns, []):
                p.publisher(topic).publish(data)
        ticks = range(m, min(m + every, n))
        for k in ticks:
            t = k * dt_ns
            p.publisher(contract.CLOCK).publish(_clock(t))
            p.publisher(contract.CONTACT_WRENCH).publish(inputs[contract.CONTACT_WRENCH][t][0])
            p.publisher(contract.JOINT_STATES).publish(inputs[contract.JOINT_STATES][t][0])
        assert p.wait(lambda: len(p.got[contract.EFFORT_COMMANDS]) >= ticks.stop, 20.0), \
            f"no command for the states up to {ticks.stop * scenario.dt:.3f} s"
    replayed = [command_from_msg(msg, 7) for msg in p.got[contract.EFFORT_COMMANDS]]
    assert [round(s * NS) for _, s in replayed] == [k * dt_ns for k in range(n)]  # in order, once each
    dtau = max(float(np.abs(tau - recorded[round(s * NS)][0]).max()) for tau, s in replayed)
    print(f"\n{name}: {n} commands replayed, max |dtau| vs recorded {dtau:.3e} N m")
    assert dtau <= 1e-9


@pytest.mark.parametrize("name", NAMES)
def test_both_readers_give_the_same_messages_and_metrics(name):
    spec, bag = golden_manifest()[name], GOLDEN / name
    scenario = scenario_for_run(spec["scenario"], spec["duration"])
    by_mcap, by_rosbags = readers.read_mcap(bag), readers.read_rosbags(bag)
    info = metadata.read_metadata_yaml(bag)
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert {t: len(v) for t, v in by_mcap.items()} == counts == {t: len(v) for t, v in by_rosbags.items()}
    assert readers.plain_by_topic(by_mcap) == readers.plain_by_topic(by_rosbags)
    metrics, taus = [], []
    ticks = [k * scenario.dt_ns for k in range(scenario.n_steps)]
    for reader in (by_mcap, by_rosbags):
        cmds = commands_by_stamp(reader[contract.EFFORT_COMMANDS])
        assert all(len(cmds[t]) == 1 for t in ticks)
        taus.append(np.array([cmds[t][0] for t in ticks]))
        metrics.append(torque_metrics(np.array(ticks) / NS, taus[-1], scenario.dt))
    assert metrics[0] == metrics[1]
    # independent of metrics.py: the largest commanded torque over the window t >= 1 s
    assert metrics[0]["max_abs_tau"] == np.abs(taus[1][round(1.0 / scenario.dt):]).max()
