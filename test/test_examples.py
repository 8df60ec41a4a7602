"""examples/smoother_client.py, run as README says against a constraint_smoother started on its
own parameters (no scenario file): it hears smoothed bounds for its own ids, and every one it
prints is at least as conservative as the raw bound at its instant (the sphere never farther from
the robot's +x side, the force limit never above the raw one), and the smoothed bound moves
before the jump."""

from __future__ import annotations

import re
import sys

from conftest import REPO

EXAMPLE = REPO / "examples" / "smoother_client.py"
SMOOTHER = [sys.executable, "-m", "constraint_smoother.node", "--ros-args",
            "-p", "free_running:=true", "-p", "obstacle_ids:=[box]", "-p", "obstacle_radii:=[0.1]",
            "-p", "obstacle_sides:=[1, 1, 1]", "-p", "force_bound_ids:=[grip]"]
LINE = re.compile(r"t = +([\d.]+) s +smoothed (box|grip):\s+(?:x = )?([\d.]+) (?:m|N) \(raw ([\d.]+)")


def test_the_example_client_gets_conservative_smoothed_bounds(spawn):
    smoother = spawn(SMOOTHER)
    client = spawn([sys.executable, str(EXAMPLE), "--duration", "2.0"])
    out, _ = client.communicate(timeout=120)
    assert client.returncode == 0, out
    assert smoother.poll() is None, smoother.stdout.read()
    seen = [(float(t), what, float(v), float(raw)) for t, what, v, raw in LINE.findall(out)]
    assert {w for _, w, _, _ in seen} == {"box", "grip"} and len(seen) >= 10, out
    for t, what, v, raw in seen:
        assert (v >= raw - 1e-9) if what == "box" else (v <= raw + 1e-9), (t, what, v, raw)
    # the anticipation: before the jump at 1 s the smoothed bounds already differ from the raw
    before = [(what, v, raw) for t, what, v, raw in seen if 0.2 < t < 1.0]
    assert any(w == "box" and v > raw + 0.01 for w, v, raw in before), out
    assert any(w == "grip" and v < raw - 1.0 for w, v, raw in before), out
