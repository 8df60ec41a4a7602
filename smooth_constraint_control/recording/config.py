"""Every parameter of the recorder and the bag player, declared once (``contract.parameters``)."""

from __future__ import annotations

from dataclasses import dataclass

from smooth_constraint_control.contract.errors import ConfigError
from smooth_constraint_control.contract.parameters import NodeConfig, parameter
from smooth_constraint_control.contract.topics import RECORDED_TOPICS

from .metadata import STORAGE_ID
from .writer import COMPRESSIONS, MIN_CHUNK_SIZE

RELIABILITIES = ("reliable", "best_effort")
CLOCK_MODES = ("auto", "generated", "recorded", "none")


@dataclass(frozen=True)
class RecorderConfig(NodeConfig):
    """The recorder's parameters (``ros2 bag record``-like, MCAP storage)."""

    output: str = parameter("", "Bag folder to create (must not exist or be empty); empty = "
                            "./rosbag2_YYYY_MM_DD-HH_MM_SS like `ros2 bag record`")
    topics: tuple = parameter(list(RECORDED_TOPICS), "Topics to record; contract topics have "
                              "known types, others are subscribed when they appear in the graph")
    storage_id: str = parameter(STORAGE_ID, "Storage format; only 'mcap'", choices=(STORAGE_ID,))
    compression: str = parameter("none", "MCAP chunk compression: none, zstd or lz4",
                                 choices=tuple(COMPRESSIONS))
    chunk_size: int = parameter(262144, "MCAP chunk size [bytes]; a chunk is written when it is "
                                "full", min=MIN_CHUNK_SIZE, max=1 << 30)
    flush_period: float = parameter(0.5, "Wall-clock period [s] at which the open chunk is written "
                                    "even if not full (bounds what a SIGKILL loses); 0 = only "
                                    "full chunks", min=0.0, max=3600.0, live=True)
    qos_depth: int = parameter(1000, "History depth of each subscription (reliable: nothing is "
                               "dropped while the recorder keeps up)", min=1, max=1000000)
    qos_reliability: str = parameter("reliable", "Subscription reliability: reliable or best_effort "
                                     "(a reliable subscription does not match best-effort "
                                     "publishers)", choices=RELIABILITIES)
    thread_priority: int = parameter(0, "SCHED_FIFO priority (1-99) of the recorder's thread "
                                     "and its middleware threads while it records (the "
                                     "system's real-time mode sets 1, beside the smoother and "
                                     "below the sim and the controller: on a host whose other "
                                     "work loads every core the bag still takes every "
                                     "message); not permitted or one CPU only: a warning and "
                                     "the default scheduler; 0 = the default scheduler",
                                     min=0, max=99)
    drain_timeout: float = parameter(1.0, "After SIGINT/SIGTERM: max time [s] to keep writing "
                                     "messages already received (stops earlier once the topics "
                                     "are quiet for 0.2 s); with closing the bag the recorder "
                                     "exits within 2 s", min=0.0, max=3600.0, live=True)
    discovery_period: float = parameter(1.0, "Wall-clock period [s] of the graph look-up for listed "
                                        "topics whose type is not in the contract", min=0.05,
                                        max=3600.0, live=True)

    def check(self) -> None:
        if not self.topics or not all(t.strip() for t in self.topics):
            raise ConfigError(f"topics {list(self.topics)!r}: give at least one non-empty topic name")
        if len(set(self.topics)) != len(self.topics):
            raise ConfigError(f"topics {list(self.topics)!r}: duplicate names")


@dataclass(frozen=True)
class PlayerConfig(NodeConfig):
    """The bag player's parameters (``ros2 bag play``-like)."""

    bag: str = parameter("", "Bag folder (with metadata.yaml) or .mcap file to play")
    topics: tuple = parameter(["*"], "Topics to replay; [\"*\"] = every topic of the bag")
    rate: float = parameter(1.0, "Replay speed factor (1.0 = recorded speed); 0.0 = as fast as "
                            "possible", min=0.0, max=1e6)
    clock: str = parameter("auto", "/clock source: auto, generated, recorded or none",
                           choices=CLOCK_MODES)
    wait_for_subscribers: float = parameter(0.0, "Max wait [s] before the first message for the "
                                            "subscribers of wait_for_topics; 0 = start at once",
                                            min=0.0, max=3600.0)
    wait_for_topics: tuple = parameter(["any"], "What wait_for_subscribers waits for: [\"any\"] = "
                                       "one subscriber on any replayed topic (/clock included), "
                                       "[\"*\"] = one on every replayed topic, or topic names "
                                       "= one on each of them")
    qos_depth: int = parameter(1000, "Minimum history depth of each publisher (raised to the "
                               "topic's message count)", min=1, max=10000000)
    ack_timeout: float = parameter(10.0, "Max wait [s] at the end for subscribers to acknowledge",
                                   min=0.0, max=3600.0)

    def check(self) -> None:
        if not self.topics or not all(self.topics):
            raise ConfigError(f"topics {list(self.topics)!r}: give topic names or [\"*\"]")
        w = list(self.wait_for_topics)
        if not w or not all(w) or (len(w) > 1 and ({"any", "*"} & set(w))):
            raise ConfigError(f"wait_for_topics {w!r}: [\"any\"], [\"*\"] or topic names")
