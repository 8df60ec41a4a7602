"""The study on a real Dask local cluster (separate worker processes): a worker killed in the
middle of the study loses only the scene it was running, which is run again; every scene is
done once, to the numbers of the same scene run here; a second study reuses them all."""

from __future__ import annotations

import json
import os
import signal
import time

import pytest

from smooth_constraint_control.study import montecarlo, scenes
from smooth_constraint_control.study.engine import Engine
from smooth_constraint_control.study.scene_runs import run_scene
from smooth_constraint_control.study.study_stats import from_columns

#: one run per scene (the raw row): what is tested here is the engine, not the methods
METHODS = (("i", "none", None),)
COUNT = 5


def test_a_worker_killed_mid_study_loses_only_its_scene(tmp_path):
    killed: dict = {}
    kept: list[str] = []
    with Engine(workers=2) as engine:
        pids = engine.worker_pids()
        assert len(set(pids.values())) == 2 and os.getpid() not in pids.values()

        def on_scene(key: str) -> None:
            kept.append(key)
            if killed:
                return
            for _ in range(200):        # the scheduler may be handing a worker its next scene
                busy = {w: keys for w, keys in engine.client.processing().items() if keys}
                if busy:
                    break
                time.sleep(0.01)
            worker, keys = next(iter(busy.items()))
            killed.update(worker=worker, pid=pids[worker], keys=list(keys))
            os.kill(pids[worker], signal.SIGKILL)

        doc = montecarlo.study(tmp_path, count=COUNT, methods=METHODS, engine=engine,
                               on_scene=on_scene, progress=False)
        engine.client.wait_for_workers(2, timeout=120)      # the nanny's new process
        after = engine.worker_pids()
        story = engine.client.story(*killed["keys"])
        again: list[str] = []
        doc2 = montecarlo.study(tmp_path, count=COUNT, methods=METHODS, engine=engine,
                                on_scene=again.append, progress=False)

    # the kill hit a worker while it ran a scene; its nanny started a new process
    assert killed and len(killed["keys"]) == 1
    assert killed["pid"] not in after.values() and len(after) == 2
    lost = killed["keys"][0][1]                 # the task's key: ("study", scene key)
    # the scheduler's story of that scene: it went to processing twice (lost, then run again)
    assert sum(1 for s in story if s[2] == "processing") >= 2, story
    # every scene done once, in order, none failed
    assert sorted(kept) == sorted(f"s{montecarlo.DEFAULT_SEED}_{i:05d}" for i in range(COUNT))
    assert doc["results"]["scene"]["index"] == list(range(COUNT))
    assert not doc["failed_scenes"]
    assert len(list((tmp_path / "study").glob("*.json"))) == COUNT
    # the lost scene, run again on the cluster, equals the same scene run in this process
    index = int(lost.rsplit("_", 1)[1])
    here = run_scene(scenes.draw(montecarlo.DEFAULT_SEED, index), METHODS)
    kept_file = json.loads((tmp_path / "study" / f"{lost}.json").read_text())
    assert kept_file["runs"] == here["runs"]           # the cache: to the last digit
    assert from_columns(doc["results"])[index]["runs"]["i"]["max_abs_tau_dot"] == \
        pytest.approx(here["runs"]["i"]["max_abs_tau_dot"], rel=1e-5)   # study.json: 6 digits
    # resumable: the same study again runs nothing and gives the same document
    assert again == []
    assert doc2["results"] == doc["results"] and doc2["summary"] == doc["summary"]
