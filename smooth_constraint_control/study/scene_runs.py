"""One scene of the study (``montecarlo``): its runs in process, one per method, and the identity
of its result (what a rerun may reuse).

:func:`run_scene` is the engine's task: the scene's scenario (:mod:`.scenes`), then for each
method of :data:`.study_stats.METHODS` one in-process run (``system.closed_loop``, the loop that
equals the ROS run bit for bit) and its metrics (the main job's, :func:`.analysis.in_process_metrics`)
with the count of steps at which the smoothed obstacle was less conservative than the raw one
(:func:`.metrics.less_conservative_steps`). A run that raises is kept as that run's error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import analysis, metrics, scenes
from .layout import inputs_fingerprint
from .metrics import less_conservative_steps
from .scenes import BASES, Scene, scene_scenario
from .study_stats import METHODS

#: the metrics of each run kept per scene
RUN_METRICS = ("max_abs_tau_dot", "max_abs_tau", "min_obstacle_distance", "rms_tracking_error",
               "peak_tau_dot_time", "qp_failures", "slack_uses", "safe_commands")


def run_scene(scene: Scene, methods=METHODS) -> dict:
    """Every method's run of one scene, in process (a worker's task); an error is kept per run."""
    out = {"scene": scene.to_dict(), "runs": {}}
    try:
        scenario = scene_scenario(scene)
    except Exception as exc:  # noqa: BLE001 - a scene the rule should not have drawn: reported
        out["error"] = f"{type(exc).__name__}: {exc}"
        return out
    out["landing"] = [round(float(v), 5) for v in scenario.obstacles[0].schedule.values[1]]
    for label, method, ratio in methods:
        sets = {"smoother": {"alpha": ratio, "beta": 1.0}} if ratio else {}
        try:
            m, series, params = analysis.in_process_metrics(scenario, method, sets, brief=True)
        except Exception as exc:  # noqa: BLE001 - one run's failure is that run's result
            out["runs"][label] = {"error": f"{type(exc).__name__}: {exc}"}
            continue
        run = {k: m[k] for k in RUN_METRICS}
        run["less_conservative_steps"] = less_conservative_steps(
            series.obstacles, series.obstacles_smoothed, series.radii_smoothed,
            np.array(scenario.obstacle_radii, float), params["constraint_smoother"])
        out["runs"][label] = run
    return out


def fingerprint(scene: Scene, code: str, methods=METHODS) -> str:
    """The identity of a scene's result: the scene, the methods, the code and its config files,
    and the study's own modules a result depends on."""
    return inputs_fingerprint([scene.to_dict(), list(methods)], BASES[scene.robot], code,
                              [Path(m.__file__) for m in (scenes, analysis, metrics)]
                              + [Path(__file__)])
