"""The videos' pictures (study/render.py) against the bag read independently: at two instants of
the golden E2 run (before and after the jump) the recorded obstacle's centre, projected with a
pinhole camera of MuJoCo's free-camera convention (written here, not the module's), falls on the
real sphere's red (where the arm is not in front of it), the smoothed sphere's centre on its blue,
and the tool, placed by Pinocchio's forward kinematics of the recorded q (the URDF loaded here),
on the arm's orange.

The frames are rendered by test/render_frames.py in a process with MUJOCO_GL set (EGL, else
OSMesa: MuJoCo picks its GL back end at import); the strip, the cursor and the encoders by the
quick main job (test_main_job.py)."""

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
RADIUS = 0.05                # [m] the sphere's (config/e2_obstacle.yaml, the golden E2's)
WIDTH, HEIGHT = 480, 352


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    """The frames, rendered with the first GL back end that works (make_videos' order)."""
    from smooth_constraint_control.study.video import BACKENDS
    out = tmp_path_factory.mktemp("frames") / "frames.npz"
    failed = []
    for backend in BACKENDS:
        env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
        proc = subprocess.run([sys.executable, str(REPO / "test" / "render_frames.py"), str(out),
                               *map(str, INSTANTS)], env=env, capture_output=True, text=True,
                              timeout=300)
        if proc.returncode == 0:
            with np.load(out) as z:
                return {k: z[k] for k in z.files}
        failed.append(f"{backend}: {(proc.stderr.strip().splitlines() or ['?'])[-1]}")
    pytest.skip(f"no GL back end renders here ({'; '.join(failed)})")


def _camera(frames):
    """(eye, forward, right, up) of MuJoCo's free camera: eye = lookat - distance * forward,
    forward from azimuth and elevation, right = forward x z."""
    distance, azimuth, elevation, _ = frames["view"]
    az, el = math.radians(azimuth), math.radians(elevation)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return frames["lookat"] - distance * forward, forward, right, np.cross(right, forward)


def _pixel(frames, point) -> tuple[int, int]:
    """(row, column) of a world point, focal length from the vertical field of view."""
    eye, forward, right, up = _camera(frames)
    v = np.asarray(point) - eye
    f = HEIGHT / 2 / math.tan(math.radians(frames["view"][3]) / 2)
    col = WIDTH / 2 + f * (v @ right) / (v @ forward)
    row = HEIGHT / 2 - f * (v @ up) / (v @ forward)
    assert 0 <= col < WIDTH and 0 <= row < HEIGHT, (point, col, row)
    return int(row), int(col)


def _disc(frames, image, centre, radius) -> list:
    """The colours at the sphere's centre and at four points half its radius from it across the
    view (the tool may hide the centre itself)."""
    _, _, right, up = _camera(frames)
    points = [centre] + [centre + 0.5 * radius * d for d in (right, -right, up, -up)]
    return [tuple(int(c) for c in image[_pixel(frames, p)]) for p in points]


def _orange(c) -> bool:
    """The arm's colour (sim_bridge.link_shapes.ROBOT_RGBA, shaded): red > green > blue."""
    r, g, b = c
    return r > g > b and r > 100 and g > 50 and r - b > 40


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
        disc = _disc(frames, plain, real, RADIUS)        # red, or the arm (orange) in front
        reds = [c for c in disc if c[0] > 150 and max(c[1:]) < 90]
        assert len(reds) >= 2 and all(c in reds or _orange(c) for c in disc), (t, "real", disc)
        disc = _disc(frames, full, smoothed, RADIUS)
        blues = [c for c in disc if c[2] > c[0] + 20 and c[2] > c[1] + 20]
        assert len(blues) >= 2 and all(c in blues or _orange(c) for c in disc), (t, "smoothed", disc)
        colour = tuple(int(c) for c in plain[_pixel(frames, data.oMf[tool].translation)])
        assert _orange(colour), (t, "tool", colour)
    assert np.linalg.norm(real_moved[1] - real_moved[0]) > 0.05   # two different places


def test_a_gif_of_the_same_runs_and_code_is_left_alone_and_another_is_written(tmp_path):
    """README's loop is rewritten only when what it shows changed: the same digest (the same
    series to 1e-6 and the same drawing code) keeps the file even where another GL drew other
    last bits; another digest writes it again."""
    from PIL import Image
    from smooth_constraint_control.study.video import _save_gif
    frames = []
    for k in range(4):
        f = np.full((120, 160, 3), 200, np.uint8)
        f[40:70, 30 + 10 * k:60 + 10 * k] = (210, 30, 30)     # a red block moving right
        frames.append(f)
    path = _save_gif(tmp_path / "loop.gif", frames, 100.0, "digest-a")
    first = path.read_bytes()
    with Image.open(path) as gif:
        assert gif.n_frames == 4 and gif.info["comment"] == b"digest-a"
    other_gl = [np.clip(f.astype(int) + 3, 0, 255).astype(np.uint8) for f in frames]
    _save_gif(path, other_gl, 100.0, "digest-a")
    assert path.read_bytes() == first
    _save_gif(path, [np.roll(f, 6, axis=1) for f in frames], 100.0, "digest-b")
    assert path.read_bytes() != first
    with Image.open(path) as gif:
        assert gif.info["comment"] == b"digest-b"


def test_the_digest_follows_the_runs_numbers_not_their_last_bits(monkeypatch):
    """_digest of two series that agree to 1e-9 is one; a centre moved by 1 mm is another."""
    import types
    from smooth_constraint_control.study import video
    rng = np.random.default_rng(7)
    arrays = {k: rng.normal(size=(50, 3)) for k in ("t", "tau", "q", "obstacles",
                                                    "obstacles_smoothed", "radii_smoothed",
                                                    "contact_force", "f_max")}
    def panel(shift):
        s = types.SimpleNamespace(**{k: v.copy() for k, v in arrays.items()})
        s.obstacles = s.obstacles + shift
        return types.SimpleNamespace(series=s, title="(i) raw bound")
    base = video._digest([panel(0.0)])
    assert video._digest([panel(1e-9)]) == base      # (rounding at 1e-6: a boundary is rare)
    assert video._digest([panel(1e-3)]) != base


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
