"""Task references of the experiments: the E2 sinusoid and the E1 hold (paper §IV).

E2 (motion): x^ref(t) = c + A sin(2π f t) e,  ẋ^ref = A ω cos(ω t) e,  ẍ^ref = -A ω² sin(ω t) e
(ω = 2π f, t = sim time), orientation held. E1 (force): position and orientation held (the frame
task then acts only tangentially, the force task along the normal). The centre c and the held
orientation default to the frame's pose at the first tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smooth_constraint_control.qp_support import fixed_order as fo

from .piece import Piece
from .tasks.frame_task import FrameReference


@dataclass
class SinusoidReference(Piece):
    centre: np.ndarray | None   # None = the frame position at the first tick
    amplitude: float
    frequency: float
    axis: np.ndarray
    rotation: np.ndarray | None = None  # None = the frame orientation at the first tick

    def __post_init__(self):
        a = np.asarray(self.axis, float)
        n = fo.norm(a)
        self.axis = a / n if n > 0 else np.zeros(3)

    def configure(self, cfg) -> None:
        """The live values: amplitude and frequency (centre and axis are fixed at start-up)."""
        self.amplitude, self.frequency = cfg.sinusoid_amplitude, cfg.sinusoid_frequency

    def initialise(self, position: np.ndarray, rotation: np.ndarray) -> None:
        if self.centre is None:
            self.centre = np.array(position, dtype=float)
        if self.rotation is None:
            self.rotation = np.array(rotation, dtype=float)

    @property
    def initialised(self) -> bool:
        return self.centre is not None and self.rotation is not None

    def numbers_key(self, state) -> tuple:
        """What the numbers depend on besides the config (the compiled build packs them again
        when it is another object): the centre and the held orientation."""
        return (self.centre, self.rotation)

    def numbers(self, state) -> np.ndarray:
        """[A, f, c (3), e (3), R^ref (9, row-major)] (c and R^ref 0 before the first tick)."""
        centre = np.zeros(3) if self.centre is None else self.centre
        rotation = np.eye(3) if self.rotation is None else self.rotation
        return np.concatenate([[self.amplitude, self.frequency], centre, self.axis,
                               np.ravel(rotation)])

    @staticmethod
    def kernel(a, par, row):
        """:meth:`at` at ``a.clock[0]`` (or the hold in contact, ``a.flags[0]``: E1) into ``a.ref``
        (rows: position, velocity, acceleration) and R^ref into ``a.R_ref``."""
        ref, R = a.ref, a.R_ref
        ref[:, :] = 0.0
        if a.flags[0]:
            for i in range(3):
                ref[0, i] = par[2 + i]
        else:
            amp, w = par[0], 2.0 * np.pi * par[1]
            t = a.clock[0]
            s, c = math.sin(w * t), math.cos(w * t)
            for i in range(3):
                ax = par[5 + i]
                ref[0, i] = par[2 + i] + amp * s * ax
                ref[1, i] = amp * w * c * ax
                ref[2, i] = -amp * w * w * s * ax
        for i in range(3):
            for j in range(3):
                R[i, j] = par[8 + 3 * i + j]

    def at(self, t: float) -> FrameReference:
        w = 2.0 * np.pi * self.frequency
        s, c = np.sin(w * t), np.cos(w * t)
        A, e = self.amplitude, self.axis
        z = np.zeros(3)
        return FrameReference(self.centre + A * s * e, A * w * c * e, -A * w * w * s * e,
                              self.rotation, z, z)


def hold_reference(position: np.ndarray, rotation: np.ndarray) -> FrameReference:
    z = np.zeros(3)
    return FrameReference(np.array(position, float), z, z, np.array(rotation, float), z, z)
