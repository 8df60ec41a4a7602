"""One run's scene drawn by MuJoCo's offscreen renderer from its recorded series (no second
simulation): the arm at the recorded q, the real obstacle at its recorded centre, the smoothed
one translucent with its safety shell (radius + the controller's d_safe of eq. 8), the E1 box
(translucent) and the tool's measured push on it as an arrow from the tool into the box.

The world is the sim's own (``sim_bridge.world.world_spec``: the same URDF, box and obstacle
bodies) plus a floor and a light, which only the picture has. The camera is a free camera
(:class:`Camera`, MuJoCo's ``fovy``) aimed at the run's workspace (:func:`frame_camera`);
test/test_video.py projects the recorded positions with its own pinhole model of it.

MuJoCo picks its GL back end when first imported, from ``MUJOCO_GL`` (egl, osmesa, glfw):
the video job (study/video.py) starts each render in a process with it set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from sim_bridge.link_shapes import ROBOT_RGBA
from sim_bridge.world import WorldSettings, obstacle_body_name, tool_frame, world_spec
from smooth_constraint_control.models.mujoco_model import qpos_indices, site_name

REAL_RGBA = (0.85, 0.12, 0.12, 1.0)
SMOOTHED_RGBA = (0.15, 0.35, 1.0, 0.35)
SAFETY_RGBA = (0.15, 0.35, 1.0, 0.12)
FORCE_RGBA = (0.1, 0.75, 0.2, 1.0)
FORCE_SCALE = 0.01          # [m/N]: the arrow of a 20 N push is 0.2 m long
BOX_RGBA = (0.8, 0.72, 0.5, 0.35)
FLOOR_RGBA = (0.9, 0.9, 0.88, 1.0)
OFFSAMPLES, SHADOW_SIZE = 0, 1024


@dataclass(frozen=True)
class Camera:
    """A free camera: the point it looks at, its distance [m], azimuth and elevation [deg]."""

    lookat: tuple[float, float, float]
    distance: float
    azimuth: float = 90.0
    elevation: float = -15.0


def frame_camera(points: np.ndarray, fovy_deg: float, aspect: float,
                 margin: float = 0.1) -> Camera:
    """A camera that sees every point of ``points`` ((m, 3): the links' origins over the run,
    the obstacles' centres, the box), the base of the arm included: aimed at the middle of their
    bounding box, back far enough that a sphere around the box, ``margin`` [m] wider (the links'
    and the spheres' own size), fits the narrower field of view."""
    pts = np.vstack([np.asarray(points, float).reshape(-1, 3), np.zeros((1, 3))])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.3) + margin
    half = math.radians(fovy_deg) / 2.0
    half = min(half, math.atan(math.tan(half) * aspect))
    return Camera(tuple(float(c) for c in centre), radius / math.sin(half))


class SceneRenderer:
    """The run's world in an offscreen renderer of ``width`` x ``height`` pixels."""

    def __init__(self, robot, scenario, safety_distance: float, width: int, height: int):
        spec = world_spec(robot, scenario, WorldSettings())
        spec.compiler.discardvisual = False     # the obstacles and the floor touch nothing
        for geom in spec.geoms:
            if geom.name.startswith("obstacle_"):
                geom.rgba = np.array(REAL_RGBA)
            elif geom.name == "contact_box":
                geom.rgba = np.array(BOX_RGBA)
            else:                       # the URDF's (collision) geometry: the arm
                geom.rgba = np.array(ROBOT_RGBA)
        floor = spec.worldbody.add_geom()
        floor.type, floor.size = mujoco.mjtGeom.mjGEOM_PLANE, np.array([3.0, 3.0, 0.05])
        floor.rgba, floor.contype, floor.conaffinity = np.array(FLOOR_RGBA), 0, 0
        light = spec.worldbody.add_light()
        light.pos, light.dir = np.array([0.5, -0.5, 3.0]), np.array([-0.15, 0.15, -1.0])
        light.diffuse = np.array([0.6, 0.6, 0.6])
        # software GL (Mesa's llvmpipe) renders and reads a 480 x 352 frame in 50 ms with MuJoCo's
        # default 4x multisampling and 4096 px shadow map, in 14 ms without multisampling and
        # with a 1024 px map (make demo's videos within 30 s)
        spec.visual.quality.offsamples, spec.visual.quality.shadowsize = OFFSAMPLES, SHADOW_SIZE
        spec.visual.headlight.ambient = np.array([0.4, 0.4, 0.4])
        spec.visual.headlight.diffuse = np.array([0.6, 0.6, 0.6])
        sky = spec.add_texture()
        sky.name, sky.type, sky.builtin = "sky", mujoco.mjtTexture.mjTEXTURE_SKYBOX, \
            mujoco.mjtBuiltin.mjBUILTIN_GRADIENT
        sky.rgb1, sky.rgb2, sky.width, sky.height = [0.93, 0.95, 0.98], [0.6, 0.68, 0.78], 64, 384
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.width, self.height = width, height
        self.renderer = mujoco.Renderer(self.model, height, width)
        self.safety_distance = float(safety_distance)
        self._qpos = qpos_indices(self.model, robot.joint_names)[0]
        self._mocap = [int(self.model.body_mocapid[mujoco.mj_name2id(
            self.model, mujoco.mjtObj.mjOBJ_BODY, obstacle_body_name(o.id))])
            for o in scenario.obstacles]
        self._largest_radius = max((o.radius for o in scenario.obstacles), default=0.0)
        self._tool_site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE,
                                            site_name(tool_frame(scenario, robot)))
        self.camera = Camera((0.0, 0.0, 0.5), 2.0)

    @property
    def fovy(self) -> float:
        return float(self.model.vis.global_.fovy)

    def pose(self, q, obstacles=()) -> None:
        """The arm at q and the real obstacles ((no, 3)) at their centres."""
        self.data.qpos[self._qpos] = q
        for mid, centre in zip(self._mocap, np.asarray(obstacles, float).reshape(-1, 3)):
            self.data.mocap_pos[mid] = centre
        mujoco.mj_kinematics(self.model, self.data)

    def tool_position(self) -> np.ndarray:
        return self.data.site_xpos[self._tool_site].copy()

    def aim(self, q_rows: np.ndarray, obstacles: np.ndarray, box_centre=None) -> Camera:
        """:attr:`camera` framed on the run: the links' origins and the tool at ``q_rows``
        ((m, n): samples of the run's q), the obstacles ((m, no, 3)) and the box's centre."""
        points = [np.asarray(obstacles, float).reshape(-1, 3)]
        for q in q_rows:
            self.pose(q)
            points += [self.data.xpos.copy(), self.tool_position()[None]]
        if box_centre is not None:
            points.append(np.asarray(box_centre, float)[None])
        self.camera = frame_camera(np.vstack(points), self.fovy, self.width / self.height,
                                   margin=0.1 + self._largest_radius)
        return self.camera

    def render(self, smoothed=(), radii=(), force=None) -> np.ndarray:
        """The picture (height, width, 3) of the posed scene with the smoothed spheres
        ((no, 3) centres and radii), their safety shells and, for the contact force on the
        robot ``force`` [N], the push -force from the tool."""
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        c = self.camera
        cam.lookat[:], cam.distance, cam.azimuth, cam.elevation = (c.lookat, c.distance,
                                                                  c.azimuth, c.elevation)
        self.renderer.update_scene(self.data, cam)
        scene = self.renderer.scene
        for centre, r in zip(np.asarray(smoothed, float).reshape(-1, 3), np.ravel(radii)):
            _add(scene, mujoco.mjtGeom.mjGEOM_SPHERE, [r, r, r], centre, SMOOTHED_RGBA)
            s = r + self.safety_distance
            _add(scene, mujoco.mjtGeom.mjGEOM_SPHERE, [s, s, s], centre, SAFETY_RGBA)
        if force is not None and float(np.linalg.norm(force)) > 0.5:
            tip = self.tool_position()
            geom = _add(scene, mujoco.mjtGeom.mjGEOM_ARROW, [0.0, 0.0, 0.0], tip, FORCE_RGBA)
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, 0.012, tip,
                                 tip - FORCE_SCALE * np.asarray(force, float))
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()


def _add(scene, kind, size, pos, rgba):
    """A geometry of the picture only (MuJoCo's user scene geoms); the new mjvGeom."""
    if scene.ngeom >= scene.maxgeom:
        raise RuntimeError("render: the scene has no room for another geometry")
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, kind, np.asarray(size, float), np.asarray(pos, float),
                        np.eye(3).ravel(), np.asarray(rgba, np.float32))
    scene.ngeom += 1
    return geom
