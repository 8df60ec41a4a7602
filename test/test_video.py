"""The videos' pictures (study/render.py) against the bag read independently: at two instants of
the golden E2 run (before and after the jump) the recorded obstacle's centre, projected with a
pinhole camera of MuJoCo's free-camera convention (written here, not the module's), falls on the
real sphere's red, the smoothed sphere's centre on its blue, and the tool, placed by Pinocchio's
forward kinematics of the recorded q (the URDF loaded here), on the arm's orange.

The frames are rendered by test/render_frames.py in a process with MUJOCO_GL=egl (MuJoCo picks
its GL back end at import); the strip, the cursor and the encoders by the quick main job
(test_main_job.py)."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from conftest import REPO
from smooth_constraint_control.contract import topics as contract
from system_support import GOLDEN, read_mcap, stamp_ns

INSTANTS = (1.0, 4.1)        # [s] before the jump at 3.8 s, and after it
WIDTH, HEIGHT = 480, 352


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    out = tmp_path_factory.mktemp("frames") / "frames.npz"
    env = {**os.environ, "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"}
    proc = subprocess.run([sys.executable, str(REPO / "test" / "render_frames.py"), str(out),
                           *map(str, INSTANTS)], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    with np.load(out) as z:
        return {k: z[k] for k in z.files}


def _pixel(frames, point) -> tuple[int, int]:
    """(row, column) of a world point: eye = lookat - distance * forward, forward from azimuth
    and elevation, right = forward x z, focal length from the vertical field of view."""
    distance, azimuth, elevation, fovy = frames["view"]
    az, el = math.radians(azimuth), math.radians(elevation)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    eye = frames["lookat"] - distance * forward
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    v = np.asarray(point) - eye
    f = HEIGHT / 2 / math.tan(math.radians(fovy) / 2)
    col = WIDTH / 2 + f * (v @ right) / (v @ forward)
    row = HEIGHT / 2 - f * (v @ up) / (v @ forward)
    assert 0 <= col < WIDTH and 0 <= row < HEIGHT, (point, col, row)
    return int(row), int(col)


def _at(messages, t_ns: int, point_of) -> np.ndarray:
    """A preview-like topic's value in force at t: its latest message stamped <= t, that
    message's last point whose time is <= t (zero-order hold)."""
    msg = max((m for _, m in messages if stamp_ns(m.header.stamp) <= t_ns),
              key=lambda m: stamp_ns(m.header.stamp))
    start = stamp_ns(msg.header.stamp)
    due = [p for p in msg.points if start + stamp_ns(p.time_from_start) <= t_ns]
    return point_of(due[-1])


def _centre(point) -> np.ndarray:
    tr = point.transforms[0].translation
    return np.array([tr.x, tr.y, tr.z])


def test_frames_show_the_spheres_and_the_arm_where_the_bag_puts_them(frames):
    msgs = read_mcap(GOLDEN / "e2_jump", (contract.JOINT_STATES, contract.OBSTACLE_PREVIEW,
                                          contract.SMOOTHED_OBSTACLES))
    model = pin.buildModelFromUrdf(str(REPO / "urdf" / "kuka_lwr4plus.urdf"))
    data = model.createData()
    tool = model.getFrameId("tool_tip")
    states = {stamp_ns(m.header.stamp): np.array(m.position) for _, m in msgs[contract.JOINT_STATES]}
    real_moved = []
    for i, t in enumerate(INSTANTS):
        t_ns = int(round(t * 1e9))
        real = _at(msgs[contract.OBSTACLE_PREVIEW], t_ns, _centre)
        smoothed = _at(msgs[contract.SMOOTHED_OBSTACLES], t_ns, _centre)
        real_moved.append(real)
        pin.framesForwardKinematics(model, data, states[t_ns])
        plain, full = frames[f"plain{i}"].astype(int), frames[f"full{i}"].astype(int)
        r, g, b = plain[_pixel(frames, real)]
        assert r > 150 and g < 90 and b < 90, (t, "real sphere", (r, g, b))
        r, g, b = full[_pixel(frames, smoothed)]
        assert b > r + 20 and b > g + 20, (t, "smoothed sphere", (r, g, b))
        r, g, b = plain[_pixel(frames, data.oMf[tool].translation)]
        assert r > g > b and r > 100 and r - b > 40, (t, "tool", (r, g, b))
    assert np.linalg.norm(real_moved[1] - real_moved[0]) > 0.05   # two different places


def test_a_gif_of_the_same_frames_is_left_alone_and_another_is_written(tmp_path):
    """README's loop is rewritten only for other pictures: the same frames with a GL's last-bit
    differences (+-2 levels) keep the file; a sphere drawn 6 px further writes it again."""
    from smooth_constraint_control.study.video import _save_gif
    rng = np.random.default_rng(3)
    frames = []
    for k in range(4):
        f = np.full((120, 160, 3), 200, np.uint8)
        f[40:70, 30 + 10 * k:60 + 10 * k] = (210, 30, 30)     # a red block moving right
        frames.append(f)
    path = _save_gif(tmp_path / "loop.gif", frames, 100.0)
    first = path.read_bytes()
    noisy = [np.clip(f.astype(int) + rng.integers(-2, 3, f.shape), 0, 255).astype(np.uint8)
             for f in frames]
    _save_gif(path, noisy, 100.0)
    assert path.read_bytes() == first
    moved = [np.roll(f, 6, axis=1) for f in frames]
    _save_gif(path, moved, 100.0)
    assert path.read_bytes() != first


def test_without_a_gl_back_end_each_video_is_one_line_and_the_job_goes_on(tmp_path, monkeypatch,
                                                                         capsys):
    """Where MuJoCo cannot render (here a MUJOCO_GL it does not know), make_videos says so in
    one line per video, naming the back end and MuJoCo's reason, and returns without them."""
    from smooth_constraint_control.study import video
    monkeypatch.setenv("MUJOCO_GL", "no_such_backend")
    made = video.make_videos(tmp_path, ["e2_i", "e2_iv", "e1_mpc"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert made == [] and len(lines) == len(video.VIDEOS), lines
    for line, v in zip(lines, video.VIDEOS):
        assert line.startswith(f"video {v.name} not rendered (MUJOCO_GL tried: no_such_backend)")
        assert "invalid value for environment variable MUJOCO_GL" in line
