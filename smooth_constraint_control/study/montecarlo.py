"""Table I over many random scenes, on a distributed engine (``make study``).

    python -m smooth_constraint_control.study.montecarlo [--scenes 200] [--seed 2015]
        [--workers 2 | --address tcp://HOST:8786] [--results results] [--fresh] [--no-progress]
        [--write-scene INDEX]

Each scene (:mod:`.scenes`: Table I's E2 with its jump, sphere, sinusoid and safety distance
drawn by a documented rule, on the LWR or the Panda) is one task of the engine (:mod:`.engine`,
Dask distributed: a local cluster of worker processes by default, an existing scheduler with
``--address``). A task runs the scene in process (``system.closed_loop``, the loop that equals
the ROS run bit for bit) once per method of :data:`.study_stats.METHODS` (Table I's rows (i)-(iv)
and the alternatives) and returns each run's metrics (the main job's, :mod:`.analysis`) and how
many 1 ms steps its smoothed obstacle was less conservative than the raw one.

Each finished scene is kept in ``DIR/study/<scene>.json`` with the code hash and the scene's
seed: a rerun (or a run interrupted by Ctrl-C and started again) keeps the scenes made by the
same code and reruns only the others (``--fresh``: all of them). A worker that dies loses only
the scene it was running, which the engine reruns. The result is ``DIR/study.json`` (the rule's
ranges, every scene with its runs' metrics, per method the distributions and the counts of
:mod:`.study_stats`) and its figure ``DIR/fig_study.png``; ``report --readme-study`` copies the
table into README.

``--write-scene INDEX`` prints scene INDEX as a scenario file (to run it over ROS:
``ros2 launch smooth_constraint_control system.launch.py scenario_file:=scene.yaml``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from contextlib import nullcontext
from pathlib import Path
from typing import Callable, Sequence

import yaml

from . import analysis
from .engine import Engine, cached_result, run_command
from .figures_study import fig_study
from .layout import code_hash
from .scene_runs import fingerprint, run_scene
from .scenes import BASES, RANGES, draw, scenario_document, scenes
from .study_stats import METHODS, summarize, to_columns

DEFAULT_SCENES = 200
DEFAULT_SEED = 2015


def study(results: str | Path, *, count: int = DEFAULT_SCENES, seed: int = DEFAULT_SEED,
          workers: int = 2, address: str | None = None, fresh: bool = False,
          progress: bool = True, methods=METHODS, engine: Engine | None = None,
          on_scene: Callable[[str], None] | None = None) -> dict:
    """Run the study into ``DIR/study/`` (one file per scene) and write ``DIR/study.json``; its
    document. ``methods``: (label, method, α/β) of each run of a scene; ``engine``: an engine
    already entered (else one is made for the run); ``on_scene(key)``: after each scene kept."""
    root = Path(results)
    cache = root / "study"
    cache.mkdir(parents=True, exist_ok=True)
    code = code_hash()
    drawn = scenes(seed, count)
    done: dict[str, dict] = {}
    todo = []
    for sc in drawn:
        fp = fingerprint(sc, code, methods)
        old = None if fresh else cached_result(cache / f"{sc.key}.json", fp)
        if old is not None:
            done[sc.key] = old
        else:
            todo.append((sc, fp))
    fps = dict((sc.key, fp) for sc, fp in todo)

    def keep(name: str, result: dict) -> None:
        out = {**result, "fingerprint": fps[name], "code": code}
        (cache / f"{name}.json").write_text(json.dumps(out) + "\n")
        done[name] = out
        if on_scene is not None:
            on_scene(name)

    def last(name: str, result: dict) -> str:
        runs = result["runs"]
        if "i" in runs and "iv" in runs and "error" not in runs["i"] and "error" not in runs["iv"]:
            return f"last: {name} (i)/(iv) {runs['i']['max_abs_tau_dot'] / runs['iv']['max_abs_tau_dot']:.0f}"
        return f"last: {name}"

    t0 = time.monotonic()
    with Engine(address, workers) if engine is None else nullcontext(engine) as eng:
        eng.run(run_scene, [(sc.key, (sc, methods)) for sc, _ in todo], keep, progress=progress,
                desc="study", initial=len(done), total=len(drawn), postfix=last)
        description = eng.description
    ordered = [{k: v for k, v in done[sc.key].items() if k not in ("fingerprint", "code")}
               for sc in drawn]
    complete = [r for r in ordered if "error" not in r]
    doc = {"engine": description, "seed": seed, "scenes": len(drawn), "code": code,
           "this_run": {"scenes_run": len(todo), "scenes_kept": len(drawn) - len(todo),
                        "wall_time": round(time.monotonic() - t0, 1)},
           "methods": [{"label": k, "method": m, "alpha_over_beta": r} for k, m, r in methods],
           "t_start": analysis.T_START, "rule": {"bases": BASES, "ranges": RANGES},
           "failed_scenes": [{"scene": r["scene"]["index"], "error": r["error"]}
                             for r in ordered if "error" in r],
           "summary": summarize(complete),
           "results": to_columns(ordered)}
    (root / "study.json").write_text(json.dumps(doc, indent=None, separators=(",", ":")) + "\n")
    return doc


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=DEFAULT_SCENES,
                        help=f"number of scenes (default {DEFAULT_SCENES})")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED,
                        help=f"the study's seed (default {DEFAULT_SEED})")
    parser.add_argument("--workers", type=int, default=2,
                        help="worker processes of the local cluster (default 2)")
    parser.add_argument("--address", default=None,
                        help="an existing Dask scheduler (tcp://host:8786) instead of a local cluster")
    parser.add_argument("--results", default="results", help="results folder (default: results)")
    parser.add_argument("--fresh", action="store_true",
                        help="rerun every scene (default: keep those made by the same code)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--write-scene", type=int, metavar="INDEX", default=None,
                        help="print scene INDEX of --seed as a scenario file and exit")
    args = parser.parse_args(argv)
    if args.scenes < 1:
        parser.error(f"--scenes {args.scenes}: at least 1")
    if args.write_scene is not None:
        if args.write_scene < 0:
            parser.error(f"--write-scene {args.write_scene}: a scene index is >= 0")
        print(yaml.safe_dump(scenario_document(draw(args.seed, args.write_scene)),
                             sort_keys=False), end="")
        return 0
    doc, status = run_command(
        lambda: study(args.results, count=args.scenes, seed=args.seed, workers=args.workers,
                      address=args.address, fresh=args.fresh, progress=not args.no_progress),
        Path(args.results) / "study", "the same command continues")
    if status is not None:
        return status
    out = Path(args.results)
    print(f"study: {out / 'study.json'} ({doc['scenes']} scenes, {doc['engine']})")
    print(f"figure: {fig_study(doc, out / 'fig_study.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
