"""benchmarks/controller_tick.py runs briefly (--repetitions) and prints median and p99 per part;
the node's executable starts with no arguments on its defaults."""

from __future__ import annotations

import subprocess
import sys
import time

from conftest import REPO


def test_benchmark_smoke():
    out = subprocess.run([sys.executable, str(REPO / "benchmarks" / "controller_tick.py"),
                          "--repetitions", "30"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert "median" in out.stdout and "p99" in out.stdout
    for cfg in ("E2", "E1", "E2/osqp"):      # E2/osqp: qp_solver osqp (the default is daqp)
        for part in ("tick", "model_update", "qp_build", "solve", "floor_osqp", "floor_daqp"):
            row = [ln for ln in lines if ln.split()[:2] == [cfg, part]]
            assert row, (cfg, part, out.stdout)
            median, p99 = map(float, row[0].split()[2:4])
            assert 0 < median <= p99
        summary = [ln for ln in lines if ln.split()[:4] == [cfg, "hard", "QP", "failures"]]
        assert summary and summary[0].split()[4] == "0," and summary[0].endswith("failures 0"), summary


def test_node_starts_without_arguments(spawn):
    exe = REPO / ".venv" / "bin" / "whole_body_controller"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "whole_body_controller.node"]
    proc = spawn(cmd)
    deadline = time.monotonic() + 30
    seen = ""
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        seen += line
        if "whole_body_controller: kuka_lwr4plus (7 joints), mode motion" in line:
            break
        if proc.poll() is not None and not line:
            break
    assert "mode motion" in seen, seen
    assert proc.poll() is None, seen
