"""The package's executables (setup.py ``console_scripts``; ``ros2 run`` and ``ros2 launch``
start these): each installs its stop signals (node_support.stop_signals) before it imports its node's
module, so a Ctrl-C during the seconds of those imports (Pinocchio, MuJoCo, numba, rclpy) is a
clean stop with exit 0, not a KeyboardInterrupt traceback.

Nothing is imported here beyond the standard library and node_support.stop_signals.
"""

from __future__ import annotations

import importlib

from smooth_constraint_control.node_support.stop_signals import install_at_entry

#: executable: the module whose ``main()`` it runs
EXECUTABLES = {
    "constraint_smoother": "constraint_smoother.node",
    "whole_body_controller": "whole_body_controller.node",
    "sim_bridge": "sim_bridge.node",
    "recorder": "smooth_constraint_control.recording.recorder_node",
    "system_container": "smooth_constraint_control.system.container",
    "bag_player": "smooth_constraint_control.recording.player_node",
}


def run(executable: str) -> int:
    """Stop signals first, then the node module's import and its ``main()``'s exit code."""
    install_at_entry()
    return importlib.import_module(EXECUTABLES[executable]).main()


def _executable(name: str):
    def main() -> int:
        return run(name)
    main.__name__ = main.__qualname__ = name
    main.__doc__ = f"The {name} executable: :func:`run`."
    return main


# the console_scripts' functions: constraint_smoother(), whole_body_controller(), sim_bridge(),
# recorder(), system_container(), bag_player()
globals().update({name: _executable(name) for name in EXECUTABLES})
