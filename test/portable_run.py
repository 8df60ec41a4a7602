"""Worker of test_portable_numerics.py, run in a subprocess with the environment under test (a
forced OpenBLAS kernel, NumPy's dispatch narrowed, numba's generic CPU): the golden bags' runs
(test/golden/manifest.yaml: scenario, method, duration) in one process, their torques and smoothed
bounds saved to the .npz given as the only argument."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import yaml

from smooth_constraint_control.system.closed_loop import run_in_process

GOLDEN = Path(__file__).resolve().parent / "golden"


def main(out: str) -> None:
    arrays = {}
    for name, spec in yaml.safe_load((GOLDEN / "manifest.yaml").read_text()).items():
        rec = run_in_process(spec["scenario"], method=spec["method"], duration=spec["duration"],
                             sets=spec.get("sets") or None)
        for field in ("tau", "obstacles_smoothed", "radii_smoothed", "f_bar", "q"):
            arrays[f"{name}/{field}"] = getattr(rec, field)
    np.savez(out, **arrays)


if __name__ == "__main__":
    main(sys.argv[1])
