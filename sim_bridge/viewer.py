"""MuJoCo's passive viewer on the sim's world for a person at a desk (parameter ``viewer``;
the launcher's ``--view``): the window shows the simulated arm, the box and the obstacles as
the loop steps them, refreshed at most :data:`RATE` times per wall second (``mujoco.viewer``:
it draws in its own thread).

The window has a model and data of its own: each :meth:`PassiveView.sync` copies the world's
positions into them (under the viewer's lock) and recomputes their kinematics, so nothing done in
the window (a reset, a mouse perturbation, a changed option) reaches the simulation or its bag.

Where no display is there (no ``DISPLAY`` nor ``WAYLAND_DISPLAY``), or GLFW cannot open one
(a stale ``DISPLAY``, ssh without X forwarding), :func:`open_view` gives None and the reason,
and the sim runs without it: GLFW is initialised here first, because the viewer's own thread
ends the process when its initialisation fails.
"""

from __future__ import annotations

import copy
import os
import time

import mujoco

#: [Hz of wall time] the window's refresh
RATE = 30.0


class PassiveView:
    """An open viewer window on a copy of the world; :meth:`sync` from the loop, :meth:`close`
    at the end."""

    def __init__(self, handle, model, data):
        self._handle, self._model, self._data = handle, model, data
        self._period = 1.0 / RATE
        self._next = 0.0

    def sync(self, world_data) -> bool:
        """Show the world's state (at most RATE Hz of wall time); False once the user closed the
        window."""
        if not self._handle.is_running():
            return False
        now = time.monotonic()
        if now >= self._next:
            self._next = now + self._period
            with self._handle.lock():
                d = self._data
                d.qpos[:], d.qvel[:] = world_data.qpos, world_data.qvel
                d.mocap_pos[:], d.mocap_quat[:] = world_data.mocap_pos, world_data.mocap_quat
                d.time = world_data.time
                mujoco.mj_kinematics(self._model, d)
            self._handle.sync()
        return True

    def close(self) -> None:
        self._handle.close()


def _display_problem() -> str:
    """Why no window can open here ("" if GLFW initialises)."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display (DISPLAY and WAYLAND_DISPLAY are unset)"
    import glfw  # lazy: GLFW (MuJoCo's dependency) is loaded only when a window is asked for
    errors = []
    glfw.set_error_callback(lambda code, text: errors.append(
        text.decode() if isinstance(text, bytes) else str(text)))
    try:
        ok = glfw.init()
    except Exception as exc:  # noqa: BLE001 - pyGLFW raises or returns False, by its settings
        ok, errors = False, errors + [f"{type(exc).__name__}: {exc}"]
    finally:
        glfw.set_error_callback(None)
    if not ok:
        display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        return f"GLFW cannot open display {display!r} ({'; '.join(errors) or 'glfw.init failed'})"
    glfw.terminate()
    return ""


def open_view(model, data) -> tuple[PassiveView | None, str]:
    """(the viewer on a copy of ``model`` and ``data``, "") or (None, why it did not open)."""
    problem = _display_problem()
    if problem:
        return None, problem
    own_model, own_data = copy.copy(model), copy.copy(data)
    try:
        import mujoco.viewer  # lazy: the viewer module loads GLFW; only when a window is asked for
        handle = mujoco.viewer.launch_passive(own_model, own_data, show_left_ui=False,
                                              show_right_ui=False)
    except Exception as exc:  # noqa: BLE001 - any GL or GLFW failure: the sim goes on without
        return None, f"the viewer did not open ({type(exc).__name__}: {exc})"
    return PassiveView(handle, own_model, own_data), ""
