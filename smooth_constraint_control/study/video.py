"""Videos of the main job's runs, drawn from what the bags recorded (make demo): Table I's rows
(i) and (iv) side by side, and E1's MPC row; each panel the scene (study/render.py: the arm, the
real sphere, the smoothed one translucent in its safety shell, E1's box and contact force) over a
strip of |τ̇| per joint with a cursor at the frame's time.

``results/video_e2.mp4``, ``results/video_e1.mp4`` (H.264 through imageio-ffmpeg: a pip wheel
that carries its own ffmpeg binary, so nothing comes from the system; mediapy calls an ffmpeg
it expects on PATH, PyAV's API is a full libav binding for the three calls needed here) and
``results/video_e2.gif``, the small loop README shows (Pillow).

Each video is rendered in a process of its own (``python -m smooth_constraint_control.study.video``)
whose ``MUJOCO_GL`` is set before MuJoCo is imported: EGL, else OSMesa; where neither renders,
one line says why and the job goes on (:func:`make_videos`).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib import font_manager

from .analysis import load_series, run_robot, scenario_and_params
from .layout import Layout
from .plotting import JOINT_COLOURS, plt, rate, row_tail, ROW_TITLE

FPS = 20                     # frames per second of sim time (the videos play in real time)
PANEL = (480, 352)           # (width, height) [px] of one scene: multiples of 16 for H.264
STRIP = 112                  # height [px] of the |τ̇| strip under a scene
HEADER = 48                  # height [px] of the title band over a scene
GIF_EVERY, GIF_SCALE = 2, 0.5  # README's loop: every 2nd frame at half size
BACKENDS = ("egl", "osmesa")
RENDER_TIMEOUT = 600.0       # [s] a render process that takes longer is stopped
MODULE = "smooth_constraint_control.study.video"


@dataclass(frozen=True)
class Video:
    name: str                     # results/<name>.mp4
    keys: tuple[str, ...]         # the rows, one panel each, left to right
    gif: bool = False             # also results/<name>.gif


VIDEOS = (Video("video_e2", ("e2_i", "e2_iv"), gif=True), Video("video_e1", ("e1_mpc",)))


def _title(record) -> str:
    if record.row.experiment == "E2":
        return ROW_TITLE.get(row_tail(record.key), record.row.label)
    return f"E1: {record.row.label}"


class Panel:
    """One run's frames: its scene renderer aimed at the run, its strip, its title."""

    def __init__(self, root: Path, key: str):
        record = Layout(root).load_record(key)
        if record is None or record.status != "ok":
            raise FileNotFoundError(f"{key}: no finished run in {root}")
        from .render import SceneRenderer  # lazy: MuJoCo's GL back end is chosen at its import
        self.series = s = load_series(record, root)
        scenario, params = scenario_and_params(record)
        d_safe = float(params["whole_body_controller"].get("safety_distance", 0.0))
        self.scene = SceneRenderer(run_robot(params), scenario, d_safe, *PANEL)
        step = max(1, len(s.t) // 40)
        self.scene.aim(s.q[::step], s.obstacles[::step],
                       None if scenario.box is None else scenario.box.center)
        self.title = _title(record)
        self.contact = scenario.box is not None
        self.rate = rate(s)
        self.rate_max = float(np.abs(self.rate[1]).max(initial=1.0))
        self.strip = self.x_of = None

    def draw_strip(self, y_max: float) -> None:
        """The |τ̇| strip on the scale every panel of the video shares (up to ``y_max``)."""
        self.strip, self.x_of = _strip(self.series, self.rate, PANEL[0], y_max)

    def frame(self, t: float) -> np.ndarray:
        s = self.series
        k = min(max(int(round((t - s.t[0]) / s.dt)), 0), len(s.t) - 1)
        self.scene.pose(s.q[k], s.obstacles[k])
        img = self.scene.render(s.obstacles_smoothed[k], s.radii_smoothed[k], s.contact_force[k])
        strip = self.strip.copy()
        x = int(round(self.x_of(s.t[k])))
        strip[:, max(x - 1, 0):x + 1] = (20, 20, 20)
        text = f"{self.title}   t = {s.t[k]:.2f} s"
        if self.contact:
            text += (f"\npush {float(np.linalg.norm(s.contact_force[k])):.1f} N, "
                     f"limit {float(np.min(s.f_max[k])):.1f} N")
        return np.vstack([_header(text), img, strip])


def _strip(series, tau_rate, width: int, y_max: float):
    """The |τ̇| strip (STRIP x width, RGB) of one run (``tau_rate``: plotting.rate's), on the log
    scale every panel shares, and the column of a time."""
    t, r = tau_rate
    t0, t1 = float(series.t[0]), float(series.t[-1])
    fig = plt.figure(figsize=(width / 100, STRIP / 100), dpi=100)
    ax = fig.add_axes([0.1, 0.2, 0.88, 0.72])
    for j in range(r.shape[1]):
        ax.plot(t, np.maximum(np.abs(r[:, j]), 1.0), color=JOINT_COLOURS[j % 7], lw=0.7)
    ax.set_yscale("log")
    ax.set_ylim(1.0, y_max)
    ax.set_xlim(t0, t1)
    ax.tick_params(labelsize=7, pad=1)
    ax.set_ylabel("|τ̇| [N m/s]", fontsize=7, labelpad=1)
    ax.grid(True, lw=0.3, alpha=0.5)
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    x0, x1 = ax.bbox.x0, ax.bbox.x1        # the axes' columns [px]
    plt.close(fig)
    return img, lambda tt: x0 + (x1 - x0) * (tt - t0) / (t1 - t0)


@lru_cache(maxsize=1)
def _font():
    from PIL import ImageFont  # lazy: only the video job draws on pictures
    return ImageFont.truetype(font_manager.findfont("DejaVu Sans"), 14)   # matplotlib's own


def _header(text: str) -> np.ndarray:
    """The title band (HEADER x PANEL width, white) with ``text`` (one or two lines)."""
    from PIL import Image, ImageDraw  # lazy: as _font
    pic = Image.new("RGB", (PANEL[0], HEADER), (255, 255, 255))
    ImageDraw.Draw(pic).multiline_text((10, 5), text, fill=(20, 20, 20), font=_font(), spacing=3)
    return np.asarray(pic)


def render_video(root: Path, video: Video) -> list[Path]:
    """The video's MP4 (and GIF), frame by frame; the files written."""
    import imageio_ffmpeg  # lazy: only the video job encodes
    panels = [Panel(root, key) for key in video.keys]
    y_max = 1.5 * max(p.rate_max for p in panels)     # the largest |τ̇| of the video in view
    for p in panels:
        p.draw_strip(y_max)
    t0 = min(float(p.series.t[0]) for p in panels)
    t1 = max(float(p.series.t[-1]) for p in panels)
    times = np.arange(t0, t1 + 1e-9, 1.0 / FPS)
    size = (PANEL[0] * len(panels), HEADER + PANEL[1] + STRIP)
    mp4 = root / f"{video.name}.mp4"
    writer = imageio_ffmpeg.write_frames(str(mp4), size, fps=FPS, codec="libx264", quality=7,
                                         macro_block_size=16)
    writer.send(None)
    gif_frames = []
    try:
        for i, t in enumerate(times):
            frame = np.ascontiguousarray(np.hstack([p.frame(t) for p in panels]))
            writer.send(frame)
            if video.gif and i % GIF_EVERY == 0:
                gif_frames.append(frame)
    finally:
        writer.close()
        for p in panels:
            p.scene.close()
    out = [mp4]
    if video.gif:
        out.append(_save_gif(root / f"{video.name}.gif", gif_frames, 1000.0 * GIF_EVERY / FPS,
                             _digest(panels)))
    return out


def _digest(panels: Sequence[Panel]) -> str:
    """What a video shows, as a hash: each run's series to 1e-6 (the agreement of two machines'
    metrics, report.AGREEMENT_ABS), its title, and the code that draws it."""
    h = hashlib.sha256()
    for p in panels:
        s = p.series
        for a in (s.t, s.tau, s.q, s.obstacles, s.obstacles_smoothed, s.radii_smoothed,
                  s.contact_force, s.f_max):
            h.update(np.round(np.nan_to_num(np.asarray(a, float), posinf=1e300), 6).tobytes())
        h.update(p.title.encode())
    for source in (Path(__file__), Path(__file__).with_name("render.py")):
        h.update(source.read_bytes())
    return h.hexdigest()[:32]


def _save_gif(path: Path, frames: Sequence[np.ndarray], ms: float, digest: str) -> Path:
    """The frames at GIF_SCALE as an endless GIF carrying ``digest`` (:func:`_digest`) as its
    comment, unless the file there carries the same: the same runs drawn by the same code on
    another machine (another GL, other last bits) leave it as it is."""
    from PIL import Image  # lazy: as _header
    if path.exists():
        try:
            with Image.open(path) as old:
                if old.info.get("comment", b"") == digest.encode():
                    return path
        except OSError:
            pass
    w, h = frames[0].shape[1], frames[0].shape[0]
    size = (int(w * GIF_SCALE) // 2 * 2, int(h * GIF_SCALE) // 2 * 2)
    pics = [Image.fromarray(f).resize(size, Image.LANCZOS).quantize(colors=96) for f in frames]
    pics[0].save(path, save_all=True, append_images=pics[1:], duration=int(ms), loop=0,
                 optimize=True, comment=digest)
    return path


# -- the job's side: one process per video --------------------------------------------------------
def _render_in_process(root: Path, video: Video, backend: str) -> subprocess.Popen:
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    return subprocess.Popen([sys.executable, "-m", MODULE, "--results", str(root),
                             "--video", video.name], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def make_videos(results: str | Path, have: Sequence[str]) -> list[Path]:
    """Every video whose rows finished (``have``: their keys), rendered two at a time, each with
    the first GL back end that works (``MUJOCO_GL`` if the user set it); the files written. A
    video that no back end renders is one line on stderr, and the job goes on."""
    root = Path(results)
    todo = [v for v in VIDEOS if all(k in have for k in v.keys)]
    backends = (os.environ["MUJOCO_GL"],) if os.environ.get("MUJOCO_GL") else BACKENDS
    out: list[Path] = []
    for video in todo:
        (root / f"{video.name}.mp4").unlink(missing_ok=True)
    running = {v.name: (v, 0, _render_in_process(root, v, backends[0])) for v in todo}
    try:
        while running:
            name, (video, attempt, proc) = next(iter(running.items()))
            try:
                text, _ = proc.communicate(timeout=RENDER_TIMEOUT)
            except subprocess.TimeoutExpired:
                proc.kill()
                text, _ = proc.communicate()
                text += f"\nstopped after {RENDER_TIMEOUT:g} s"
                attempt = len(backends)          # a render this slow: not again with another
            del running[name]
            if proc.returncode == 0:
                out += [Path(line.split(" ", 1)[1]) for line in text.splitlines()
                        if line.startswith("video: ")]
            elif attempt + 1 < len(backends):
                running[name] = (video, attempt + 1,
                                 _render_in_process(root, video, backends[attempt + 1]))
            else:
                why = (text.strip().splitlines() or ["no output"])[-1]
                print(f"video {video.name} not rendered (MUJOCO_GL tried: "
                      f"{', '.join(backends[:attempt + 1])}): {why}", file=sys.stderr)
    finally:       # Ctrl-C or an error here: no render process outlives the job
        for _, _, proc in running.values():
            proc.kill()
            proc.wait()
    return out


def _check_gl() -> None:
    """MuJoCo renders with this process's MUJOCO_GL, else its error (before any run is read)."""
    import mujoco  # lazy: MuJoCo takes its GL back end from MUJOCO_GL when first imported
    mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 8, 8).close()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", default="results", help="the main job's results folder")
    parser.add_argument("--video", choices=[v.name for v in VIDEOS], action="append",
                        help="the video(s) to render (default: every one)")
    args = parser.parse_args(argv)
    names = args.video or [v.name for v in VIDEOS]
    _check_gl()
    for video in (v for v in VIDEOS if v.name in names):
        for path in render_video(Path(args.results), video):
            print(f"video: {path}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
