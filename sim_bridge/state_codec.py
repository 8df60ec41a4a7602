"""The per-step messages of the sim as serialized bytes: ``/clock``, ``/contact_wrench`` and
``/joint_states`` written in place into the CDR bytes of their own messages
(node_support.cdr_layout), what the node publishes (``publish(bytes)``) every step; the
previews of an MPC step by node_support.bound_codecs.

The codecs are node_support.state_codecs' (the controller reads /joint_states and
/contact_wrench with the same layouts), found once from marker values: the bytes equal what a
publisher of the messages of :mod:`.messages` (``clock_msg``, ``wrench_msg``,
``joint_state_msg``) sends, CDR's alignment padding aside (zeros here;
test/test_sim_state_codec.py, also against the bytes an rclpy subscription receives). Building
and serializing the three messages took ≈ 60 µs a step, the bytes take ≈ 3 µs
(benchmarks/sim_step.py).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from smooth_constraint_control.contract import topics
from smooth_constraint_control.contract.bound_msgs import time_to_msg
from smooth_constraint_control.node_support.cdr_layout import LayoutError, Markers, layout_of
from smooth_constraint_control.node_support.bound_codecs import force_preview_codec, obstacle_preview_codec
from smooth_constraint_control.node_support.state_codecs import ClockCodec, JointStateCodec, WrenchCodec

from .link_shapes import LinkShape
from .messages import robot_markers_msg
from .world import ContactWrench, SimWorld


def time_ns(t: float) -> int:
    """Seconds to the nanoseconds of the stamp (``bound_msgs.time_to_msg``)."""
    return int(round(t * 1e9))


class SimStateCodec:
    """The serialized /clock, /contact_wrench and /joint_states of a step, and the previews of an
    MPC step (module docstring)."""

    def __init__(self, joint_names: Sequence[str]):
        self._clock = ClockCodec()
        self._wrench = WrenchCodec()
        self._js = JointStateCodec(joint_names)
        self._force_preview = force_preview_codec()
        self._obstacle_preview = obstacle_preview_codec()

    def prepare(self, player) -> None:
        """The layouts of every shape the run's previews take (ScenarioPlayer.preview_points),
        made before the loop: each new shape cost ≈ 1 ms at the MPC step where it first came,
        an overrun of every real-time E2 run at t = 2.3-2.4 s (the jump entering the horizon)."""
        sc = player.scenario
        force_points, obstacle_points = player.preview_points()
        for points in sorted(force_points):
            self._force_preview.prepare(sc.force_bound_ids, points)
        for points in sorted(obstacle_points):
            self._obstacle_preview.prepare(sc.obstacle_ids, points)

    def step(self, world: SimWorld, k: int, previews: bool = True) -> list[tuple[str, object]]:
        """What the node publishes for the state of step k, in the lockstep protocol's order
        (docs/lockstep_protocol.md): [(topic, bytes or message)] — /clock, the two previews on
        MPC steps (node_support.bound_codecs), /contact_wrench, /joint_states."""
        p = world.player
        ns = p.t_ns(k)          # = time_ns(p.time(k)): k dt in ns, exact in float64
        wrench = world.contact_wrench()
        state = (topics.CONTACT_WRENCH, self._wrench.encode(ns, wrench.force, wrench.torque)), \
            (topics.JOINT_STATES, self._js.encode(ns, *world.state_views()))
        if not (previews and p.is_mpc_step(k)):
            return [(topics.CLOCK, self._clock.encode(ns)), *state]
        return [(topics.CLOCK, self._clock.encode(ns)),
                (topics.FORCE_LIMIT_PREVIEW, self._force_preview.encode(p.force_preview(k))),
                (topics.OBSTACLE_PREVIEW, self._obstacle_preview.encode(p.obstacle_preview(k))),
                *state]

    def clock(self, ns: int) -> bytes:
        return self._clock.encode(ns)

    def wrench(self, ns: int, wrench: ContactWrench) -> bytes:
        return self._wrench.encode(ns, wrench.force, wrench.torque)

    def joint_state(self, ns: int, q: np.ndarray, qd: np.ndarray, effort: np.ndarray) -> bytes:
        return self._js.encode(ns, q, qd, effort)


class RobotMarkersCodec:
    """``/robot_markers`` of one robot's shapes as bytes: the poses and the stamps written into
    the CDR bytes of ``robot_markers_msg`` (a layout found from marker values, like the state's);
    a shape whose constant fields hit a marker value takes the general path (the message itself,
    built each time and serialized by the publish: ~1 ms for 20 shapes)."""

    def __init__(self, shapes: Sequence[LinkShape]):
        self._shapes = list(shapes)
        m = Markers()
        poses, stamps = m.floats((len(self._shapes), 7)), m.seconds(len(self._shapes))
        template = robot_markers_msg(0.0, self._shapes, poses)
        for marker, t in zip(template.markers, stamps):
            marker.header.stamp = time_to_msg(t)
        try:
            self._layout = layout_of(template, {"pose": poses}, {"stamp": stamps})
        except LayoutError:
            self._layout = None

    def encode(self, ns: int, poses: np.ndarray):
        """The bytes of the markers at ``poses`` ((n, 7)) stamped ``ns`` [integer ns] (the
        MarkerArray itself on the general path: a publisher takes either)."""
        if self._layout is None:
            return robot_markers_msg(ns * 1e-9, self._shapes, poses)
        return self._layout.encode({"pose": poses}, {"stamp": np.full(len(self._shapes), ns)})
