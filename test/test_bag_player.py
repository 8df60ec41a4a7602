"""bag_player over ROS: a bag written with known content is replayed (player process) into an
in-process subscriber, which must receive the same messages in order and /clock advancing."""

from __future__ import annotations

import sys
import time

import pytest
from rclpy.serialization import serialize_message

from conftest import wait_for
from smooth_constraint_control.recording import readers, writer
from smooth_constraint_control.contract import topics as contract
from system_support import ThreadedParticipant
from test_bag_samples import clock_message, clock_ns, expected

PY = sys.executable
PLAYED = [contract.JOINT_STATES, contract.CONTACT_WRENCH, contract.MARKERS]


def make_bag(path, rounds):
    """Round k: /clock = clock_ns(k) and each topic's expected(k), all logged at clock_ns(k)."""
    with writer.BagWriter(path) as w:
        for t in [contract.CLOCK, *PLAYED]:
            w.add_topic(t, contract.TOPIC_TYPES[t])
        for k in range(rounds):
            w.write(contract.CLOCK, clock_ns(k), serialize_message(clock_message(k)))
            for t in PLAYED:
                w.write(t, clock_ns(k), serialize_message(expected(t, k)))
    return path


class Listener(ThreadedParticipant):
    """Subscribes (reliable, deep history) in its own context, spinning in a thread."""

    def __init__(self, topics):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        super().__init__("bag_player_listener")
        self.got = {t: [] for t in topics}
        qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        for topic, type_name in topics.items():
            self.node.create_subscription(contract.message_class(type_name), topic,
                                          lambda m, t=topic: self.got[t].append(m), qos)
        self.start()

    def plain(self, topic):
        return [readers.to_plain(m) for m in list(self.got[topic])]

    def clock(self):
        return [m.clock.sec * 1_000_000_000 + m.clock.nanosec for m in list(self.got["/clock"])]



@pytest.fixture
def listener_factory():
    made = []

    def make(topics):
        made.append(Listener(topics))
        return made[-1]

    yield make
    for lis in made:
        lis.close()


def player(spawn, bag, *params, remap=(), wait=("wait_for_topics:=[\"*\"]",)):
    cmd = [PY, "-m", "smooth_constraint_control.recording.player_node", "--ros-args",
           "-p", f"bag:={bag}", "-p", "wait_for_subscribers:=30.0"]
    for p in wait:
        cmd += ["-p", p]
    for p in params:
        cmd += ["-p", p]
    for r in remap:
        cmd += ["-r", r]
    return spawn(cmd)


def test_replay_at_recorded_times_with_the_recorded_clock(spawn, tmp_path, listener_factory):
    rounds = 60
    bag = make_bag(tmp_path / "golden", rounds)
    lis = listener_factory({t: contract.TOPIC_TYPES[t] for t in [contract.CLOCK, *PLAYED]})
    proc = player(spawn, bag, "rate:=0.5")
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0, out
    assert f"played {rounds * 4} messages" in out
    assert wait_for(lambda: all(len(lis.got[t]) >= rounds for t in lis.got), timeout=20)
    for t in PLAYED:
        assert lis.plain(t) == [readers.to_plain(expected(t, k)) for k in range(rounds)], t
    assert lis.clock() == [clock_ns(k) for k in range(rounds)]  # the recorded /clock, in order


def test_fast_replay_filtered_remapped_with_generated_clock(spawn, tmp_path, listener_factory):
    rounds = 200
    bag = make_bag(tmp_path / "golden", rounds)
    lis = listener_factory({"/replay/joint_states": "sensor_msgs/msg/JointState",
                            contract.JOINT_STATES: "sensor_msgs/msg/JointState",
                            contract.CONTACT_WRENCH: "geometry_msgs/msg/WrenchStamped",
                            contract.CLOCK: "rosgraph_msgs/msg/Clock"})
    proc = player(spawn, bag, "rate:=0.0", "topics:=[/joint_states]", "clock:=generated",
                  remap=["/joint_states:=/replay/joint_states"])
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0, out
    assert wait_for(lambda: len(lis.got["/replay/joint_states"]) >= rounds
                    and len(lis.got[contract.CLOCK]) >= rounds, timeout=20)
    assert lis.plain("/replay/joint_states") == \
        [readers.to_plain(expected(contract.JOINT_STATES, k)) for k in range(rounds)]
    clock = lis.clock()  # generated from the log times: one per new time, strictly advancing
    assert clock == [clock_ns(k) for k in range(rounds)]
    assert lis.got[contract.JOINT_STATES] == [] and lis.got[contract.CONTACT_WRENCH] == []


def test_by_default_it_waits_for_one_late_subscriber_and_says_so(spawn, tmp_path, listener_factory):
    """wait_for_topics ["any"] (the default): a listener of /clock alone, started after the
    player, gets every /clock of the bag; the player said what it waited for and what came."""
    rounds = 50
    bag = make_bag(tmp_path / "golden", rounds)
    proc = player(spawn, bag, "rate:=0.0", wait=())
    time.sleep(2.0)                      # the player is up and waiting, nobody listens yet
    assert proc.poll() is None
    lis = listener_factory({contract.CLOCK: contract.TOPIC_TYPES[contract.CLOCK]})
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0, out
    assert "waiting up to 30 s for a subscriber on any replayed topic" in out, out
    assert "subscribed: ['/clock']; playing" in out, out
    assert wait_for(lambda: len(lis.got[contract.CLOCK]) >= rounds, timeout=20)
    assert lis.clock() == [clock_ns(k) for k in range(rounds)]


def test_a_listed_topic_without_subscriber_is_waited_for_then_named(spawn, tmp_path, listener_factory):
    bag = make_bag(tmp_path / "golden", 5)
    lis = listener_factory({contract.CLOCK: contract.TOPIC_TYPES[contract.CLOCK]})
    proc = spawn([PY, "-m", "smooth_constraint_control.recording.player_node", "--ros-args",
                  "-p", f"bag:={bag}", "-p", "wait_for_subscribers:=3.0", "-p", "rate:=0.0",
                  "-p", "wait_for_topics:=[/joint_states, /not_in_the_bag]"])
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0, out
    assert "not replayed, not waited for: ['/not_in_the_bag']" in out, out
    assert "no subscriber after 3 s on ['/joint_states']; playing" in out, out
    assert wait_for(lambda: len(lis.got[contract.CLOCK]) >= 1, timeout=20)


@pytest.mark.parametrize("value", ['["any", "/clock"]', '["*", "any"]', '[""]'])
def test_wait_for_topics_mixing_words_and_names_is_refused(spawn, tmp_path, value):
    bag = make_bag(tmp_path / "golden", 2)
    proc = spawn([PY, "-m", "smooth_constraint_control.recording.player_node", "--ros-args",
                  "-p", f"bag:={bag}", "-p", f"wait_for_topics:={value}"])
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 1 and "wait_for_topics" in out and "Traceback" not in out, out


def test_missing_bag_is_an_error(spawn, tmp_path):
    proc = spawn([PY, "-m", "smooth_constraint_control.recording.player_node", "--ros-args",
                  "-p", f"bag:={tmp_path / 'nothing'}"])
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode != 0 and "no such file" in out
