"""Regenerate the golden bags of test/golden/ with the running system (over ROS, lockstep).

    .venv/bin/python scripts/make_golden_bags.py            # all of them (≈ 2 min)
    .venv/bin/python scripts/make_golden_bags.py e2_jump    # one

Each golden bag is a real run of ``smooth_constraint_control.system.run`` (the four processes, the
recorder with zstd chunks) from t = 0 to just past the scenario's discontinuity, so a fresh node
fed its inputs from t = 0 reproduces its outputs (test/test_system_replay.py): E1 until 0.5 s
after the 5 s force-limit step, E2 until 0.4 s after the 3.8 s obstacle jump. The script checks
the bag is complete (one message per step / MPC step) and writes ``test/golden/manifest.yaml``
(what made each bag: scenario, method, duration, git commit). When to regenerate: see
test/golden/README.md.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parent.parent
GOLDEN_DIR = REPO / "test" / "golden"
MANIFEST = GOLDEN_DIR / "manifest.yaml"

#: name -> how the system makes it (run_system arguments)
GOLDEN = {
    "e1_step": {"scenario": "e1_force.yaml", "method": "mpc", "duration": 5.5,
                "about": "E1: push on the box, f_max 50 N -> 12 N at 5 s"},
    "e2_jump": {"scenario": "e2_obstacle.yaml", "method": "mpc", "duration": 4.2,
                "about": "E2: sinusoid tracking, the obstacle jumps onto the path at 3.8 s"},
}
RECORDER_PARAMS = ["compression:=zstd"]


def _git_commit() -> str:
    try:
        out = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain"], capture_output=True,
                               text=True, check=True).stdout.strip()
        return out + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def make(name: str, spec: dict) -> dict:
    """Run the system for one golden bag; move it into test/golden/<name>; its manifest entry."""
    from smooth_constraint_control.recording import metadata
    from smooth_constraint_control.system.launcher import run_system

    with tempfile.TemporaryDirectory(prefix=f"golden_{name}_") as tmp:
        bag = Path(tmp) / name  # the recorder names the file after the folder: <name>_0.mcap
        result = run_system(spec["scenario"], method=spec["method"], duration=spec["duration"],
                            bag=bag, log_dir=Path(tmp) / "logs", progress=True,
                            recorder_params=RECORDER_PARAMS)
        if not result.ok:
            raise SystemExit(f"{name}: the run failed: {result.returncodes} {result.problems} "
                             f"(logs kept in {Path(tmp) / 'logs'} until exit)")
        target = GOLDEN_DIR / name
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(bag, target)
    info = metadata.read_metadata_yaml(target)
    size = sum(f.stat().st_size for f in target.iterdir())
    print(f"{name}: {info['message_count']} messages, {size / 1e6:.2f} MB, real-time factor "
          f"{result.real_time_factor:.3f}")
    return {**spec, "sets": {}, "recorder_params": list(RECORDER_PARAMS),
            "message_count": info["message_count"], "bytes": size,
            "made": _dt.date.today().isoformat(), "commit": _git_commit()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help=f"golden bags to make (default: all of {sorted(GOLDEN)})")
    args = parser.parse_args(argv)
    names = args.names or list(GOLDEN)
    unknown = sorted(set(names) - set(GOLDEN))
    if unknown:
        parser.error(f"unknown golden bag(s) {unknown}; known: {sorted(GOLDEN)}")
    GOLDEN_DIR.mkdir(parents=True, exist_ok=True)
    manifest = yaml.safe_load(MANIFEST.read_text()) if MANIFEST.exists() else {}
    for name in names:
        manifest[name] = make(name, GOLDEN[name])
    MANIFEST.write_text("# Written by scripts/make_golden_bags.py: how each golden bag was made.\n"
                        + yaml.safe_dump(manifest, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
