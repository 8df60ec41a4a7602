"""The frame task's PD (§II.A) with the position-error saturation: hand-computed commands."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from whole_body_controller.config import ControllerConfig
from whole_body_controller.tasks.frame_task import FrameReference, FrameTask

KP, KD = 400.0, 40.0


def _command(e_pos, e_max, v=np.zeros(3)):
    task = FrameTask(None, "tool_tip")
    task.configure(ControllerConfig(kp_position=KP, kd_position=KD, kp_orientation=100.0,
                                    kd_orientation=20.0, max_position_error=e_max))
    fs = SimpleNamespace(position=np.zeros(3), rotation=np.eye(3),
                         velocity=np.concatenate([v, np.zeros(3)]))
    ref = FrameReference(np.asarray(e_pos, float), np.zeros(3), np.array([0.0, 0.0, 1.0]),
                         np.eye(3), np.zeros(3), np.zeros(3))
    return task.command(fs, ref), task


def test_error_below_e_max_is_the_plain_pd():
    cmd, task = _command([0.01, -0.005, 0.0], 0.02, v=np.array([0.1, 0.0, 0.0]))
    np.testing.assert_allclose(cmd[:3], [1.0 * 0 + KP * 0.01 - KD * 0.1, KP * -0.005, 1.0],
                               atol=1e-12)
    np.testing.assert_allclose(cmd[3:], 0.0, atol=1e-12)


def test_error_above_e_max_is_clamped_to_its_norm_along_its_direction():
    e = np.array([0.3, -0.4, 0.0])                        # ‖e‖ = 0.5 m
    cmd, task = _command(e, 0.02)
    np.testing.assert_allclose(cmd[:3], KP * 0.02 * e / 0.5 + [0, 0, 1.0], atol=1e-12)
    np.testing.assert_allclose(task.last_error[:3], e)    # the error reported is not clamped
    off, _ = _command(e, 0.0)                             # e_max = 0: no saturation
    np.testing.assert_allclose(off[:3], KP * e + [0, 0, 1.0], atol=1e-12)


def test_saturation_is_continuous_at_e_max():
    d = np.array([1.0, 2.0, -2.0]) / 3.0
    below, _ = _command(d * (0.02 - 1e-9), 0.02)
    above, _ = _command(d * (0.02 + 1e-9), 0.02)
    assert np.abs(below - above).max() == pytest.approx(0.0, abs=1e-6)
