"""MuJoCo's passive viewer on the sim's world for a person at a desk (parameter ``viewer``;
the launcher's ``--view``): the window shows the simulated arm, the box and the obstacles as
the loop steps them, refreshed at most ``rate`` times per wall second (``mujoco.viewer``: it
draws in its own thread from a copy the loop hands over in :meth:`PassiveView.sync`).

Where no display is there (no ``DISPLAY`` nor ``WAYLAND_DISPLAY``) or the window cannot open,
:func:`open_view` gives None and the reason, and the sim runs without it.
"""

from __future__ import annotations

import os
import time


class PassiveView:
    """An open viewer window; :meth:`sync` from the loop, :meth:`close` at the end."""

    def __init__(self, handle, rate: float = 30.0):
        self._handle = handle
        self._period = 1.0 / rate
        self._next = 0.0

    def sync(self) -> bool:
        """Hand the world's state to the window (at most ``rate`` Hz of wall time); False once
        the user closed it."""
        if not self._handle.is_running():
            return False
        now = time.monotonic()
        if now >= self._next:
            self._next = now + self._period
            self._handle.sync()
        return True

    def close(self) -> None:
        self._handle.close()


def open_view(model, data) -> tuple[PassiveView | None, str]:
    """(the viewer, "") or (None, why it did not open)."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return None, "no display (DISPLAY and WAYLAND_DISPLAY are unset)"
    try:
        import mujoco.viewer  # lazy: GLFW is loaded only when a window is asked for
        handle = mujoco.viewer.launch_passive(model, data, show_left_ui=False,
                                              show_right_ui=False)
    except Exception as exc:  # noqa: BLE001 - any GL or GLFW failure: the sim goes on without
        return None, f"the viewer did not open ({type(exc).__name__}: {exc})"
    return PassiveView(handle), ""
