"""The results folder of one invocation of the main job, and the identity of a run (for --resume)."""

from __future__ import annotations

import hashlib
import json
import shutil
import signal
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Sequence

from smooth_constraint_control.contract.paths import SOURCE_ROOT, config_path

from .rows import Row

@dataclass
class RunRecord:
    """What ``DIR/runs/<key>.json`` says about one finished (or failed) run."""

    key: str
    spec: dict
    mode: str            # "ros" or "in-process"
    duration: float      # simulated run length [s]
    fingerprint: str
    status: str          # "ok" or "failed"
    data: str            # bag folder (ros) or series .npz (in-process), relative to DIR
    wall_time: float
    problems: list = field(default_factory=list)
    code: str = ""       # code_hash() when the run started

    @property
    def row(self) -> Row:
        return Row(**self.spec)


class Layout:
    """Where the results of one invocation go."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def bag(self, key): return self.root / "bags" / key
    def series(self, key): return self.root / "series" / f"{key}.npz"
    def logs(self, key): return self.root / "logs" / key
    def record(self, key): return self.root / "runs" / f"{key}.json"

    def load_record(self, key) -> RunRecord | None:
        try:
            return RunRecord(**json.loads(self.record(key).read_text()))
        except (OSError, ValueError, TypeError):
            return None

    def save_record(self, rec: RunRecord) -> None:
        path = self.record(rec.key)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(asdict(rec), indent=1))
        tmp.replace(path)

    def clear(self, key) -> None:
        """Remove what an earlier run of ``key`` left (a bag folder must not exist for a new run)."""
        for p in (self.bag(key), self.logs(key)):
            if p.exists():
                shutil.rmtree(p)
        for p in (self.series(key), self.record(key)):
            p.unlink(missing_ok=True)


#: Modules that only read results: a change to them does not change a run.
_ANALYSIS = "smooth_constraint_control/study"


def code_hash() -> str:
    """Hash of the code and model a run executes (the four packages' sources, the C++ model
    update and setup.py, which compiles it; the URDF; the study, which only reads results, is
    left out)."""
    h = hashlib.sha256()
    files = [p for d in ("smooth_constraint_control", "constraint_smoother", "whole_body_controller",
                         "sim_bridge") for p in sorted((SOURCE_ROOT / d).rglob("*.py"))
             if not p.relative_to(SOURCE_ROOT).as_posix().startswith(_ANALYSIS)]
    files += sorted((SOURCE_ROOT / "whole_body_controller" / "native").glob("*.cpp"))
    files += [SOURCE_ROOT / "setup.py"]
    for p in files + sorted((SOURCE_ROOT / "urdf").glob("*.urdf")):
        h.update(p.relative_to(SOURCE_ROOT).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def inputs_fingerprint(spec, scenario_file: str, code: str, files: Sequence[Path] = ()) -> str:
    """Identity of a result: ``spec`` (JSON), the scenario and node config files, the code hash
    and the bytes of ``files`` (e.g. the study modules it depends on); what ``--resume`` and the
    study's cache compare, so a result made by other code or parameters is never reused."""
    h = hashlib.sha256(json.dumps(spec, sort_keys=True).encode())
    for name in (scenario_file, "controller.yaml", "smoother.yaml", "sim_bridge.yaml"):
        h.update(config_path(name).read_bytes())
    h.update(code.encode())
    for path in files:
        h.update(Path(path).read_bytes())
    return h.hexdigest()[:16]


def fingerprint(row: Row, mode: str, duration: float, code: str | None = None) -> str:
    """Identity of a run: the row, the mode, the duration, the scenario and node config files and
    the code (so ``--resume`` never reuses a run made by other code or parameters)."""
    return inputs_fingerprint([row.spec(), mode, duration], row.scenario, code or code_hash())


def quiet_worker() -> None:
    """Worker processes leave Ctrl-C to the main process (which cancels their work)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
