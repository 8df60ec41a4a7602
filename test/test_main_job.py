"""The main job (the paper's experiments, make demo): ``python -m smooth_constraint_control.study.experiments``.

Over ROS, ``--quick`` (E1 and E2 cut at 6.5 s, after the events that matter), E1 baseline and MPC,
E2 (i)-(iv), two runs at a time (each in its own ROS domain), recorded to bags: the orderings and
the safety targets are asserted from the metrics computed from those bags, and spot-checked
against the bags read independently (the mcap reader, not the series code); ``--in-process``
gives the same metrics as the runs over ROS; Ctrl-C keeps the finished runs. The pure pieces
(row definitions, ``--set`` round trip, metric alignment) are checked against hand values.
"""

from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO, wait_for
from smooth_constraint_control.recording import metadata, readers
from smooth_constraint_control.study import analysis, report, rows, runs
from smooth_constraint_control.contract import topics as contract
from smooth_constraint_control.study.series import ControllerLog, RunSeries
from smooth_constraint_control.system.run_config import node_parameters, parse_sets, scenario_for_run
from system_support import commands_by_stamp, processes_mentioning, read_mcap as _read_mcap, stamp_ns

JOB = [sys.executable, "-m", "smooth_constraint_control.study.experiments"]
QUICK_ROWS = ("e1_baseline", "e1_mpc", "e2_i", "e2_ii", "e2_iii", "e2_iv")
EQUAL_ROWS = ("e1_mpc", "e2_iv")   # rerun in process: the force MPC and the dynamic obstacle MPC
# metrics that depend on wall time or on how the run was made, not on the loop's numbers
NOT_COMPARED = {"controller_solve", "smoother_solve", "controller_solve_sampled", "source",
                "lockstep_misses"}

_QUICK: dict = {}   # the quick job's results, shared by the tests that read them


def _quick() -> tuple[Path, dict]:
    if "doc" not in _QUICK:
        pytest.skip("the quick job over ROS did not run or failed (see test_quick_job_over_ros)")
    return _QUICK["dir"], _QUICK["doc"]


def _rate(doc, key) -> float:
    return doc["rows"][key]["metrics"]["max_abs_tau_dot"]


# -- over ROS --------------------------------------------------------------------------------------
def test_quick_job_over_ros(spawn, tmp_path_factory, record_property):
    out = tmp_path_factory.mktemp("quick_ros")
    t0 = time.monotonic()
    proc = spawn([*JOB, "--quick", "--results", str(out), "--rows", ",".join(QUICK_ROWS),
                  "--jobs", "2", "--no-progress"])
    text, _ = proc.communicate(timeout=900)
    record_property("wall_time", time.monotonic() - t0)
    assert proc.returncode == 0, text
    assert processes_mentioning(str(out)) == []          # every launcher and node stopped
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["mode"] == "ros" and doc["quick"] is True
    for key in QUICK_ROWS:
        row = doc["rows"][key]
        assert row["status"] == "ok" and not row["error"], (key, row["error"])
        m = row["metrics"]
        assert m["source"] == "bag"
        assert m["window"] == [1.0, pytest.approx(6.499)]
        assert (out / "bags" / key / "metadata.yaml").is_file()
        assert m["qp_failures"] == 0 and m["safe_commands"] == 0, (key, m)
    for name in ("table.md", "fig09_10_e1_force.png", "fig11_e2_path.png", "fig12_e2_rows.png",
                 "fig_methods.png"):
        assert (out / name).stat().st_size > 1000, name
    _QUICK.update(dir=out, doc=doc)


def test_the_videos_play_every_frame_of_the_runs():
    """make demo's videos (study/video.py), made from the quick job's bags: as many frames as
    the runs have sim time at video.FPS, two panels for Table I, README's loop beside it."""
    import imageio_ffmpeg
    from smooth_constraint_control.study import video
    out, _ = _quick()
    for name, panels in (("video_e2", 2), ("video_e1", 1)):
        frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out / f"{name}.mp4"))
        assert frames == int(6.499 * video.FPS) + 1, (name, frames)
        meta = next(imageio_ffmpeg.read_frames(str(out / f"{name}.mp4")))
        assert meta["size"] == (panels * video.PANEL[0], video.HEADER + video.PANEL[1] + video.STRIP)
    from PIL import Image
    gif = Image.open(out / "video_e2.gif")
    assert gif.n_frames == len(range(0, int(6.499 * video.FPS) + 1, video.GIF_EVERY))


def test_the_robot_markers_are_pinocchios_placements():
    """/robot_markers of a quick bag, at five instants, against the collision geometry's
    placements by Pinocchio (the URDF loaded here) at the /joint_states of the same stamp: one
    marker per collision shape, sphere/cylinder sizes of the URDF, in world, 30 Hz of sim time."""
    import pinocchio as pin
    from visualization_msgs.msg import Marker
    out, _ = _quick()
    msgs = _read_mcap(out / "bags" / "e2_iv", (contract.ROBOT_MARKERS, contract.JOINT_STATES))
    states = {stamp_ns(m.header.stamp): np.array(m.position) for _, m in msgs[contract.JOINT_STATES]}
    arrays = [m for _, m in msgs[contract.ROBOT_MARKERS]]
    stamps = [stamp_ns(a.markers[0].header.stamp) for a in arrays]
    assert np.all(np.diff(stamps) == 33_000_000) and stamps[0] == 0
    urdf = str(REPO / "urdf" / "kuka_lwr4plus.urdf")
    model = pin.buildModelFromUrdf(urdf)
    geom = pin.buildGeomFromUrdf(model, urdf, pin.GeometryType.COLLISION)
    data, gdata = model.createData(), geom.createData()
    for a in arrays[:: len(arrays) // 5][:5]:
        t_ns = stamp_ns(a.markers[0].header.stamp)
        pin.updateGeometryPlacements(model, data, geom, gdata, states[t_ns])
        assert len(a.markers) == geom.ngeoms
        for m, g, placement in zip(a.markers, geom.geometryObjects, gdata.oMg):
            assert m.header.frame_id == "world" and stamp_ns(m.header.stamp) == t_ns
            p, o = m.pose.position, m.pose.orientation
            assert np.allclose([p.x, p.y, p.z], placement.translation, atol=1e-12)
            rot = pin.Quaternion(o.w, o.x, o.y, o.z).toRotationMatrix()
            assert np.allclose(rot, placement.rotation, atol=1e-12)
            shape = g.geometry
            if m.type == Marker.SPHERE:
                assert m.scale.x == pytest.approx(2 * shape.radius)
            else:
                assert m.type == Marker.CYLINDER
                assert (m.scale.x, m.scale.z) == pytest.approx((2 * shape.radius, 2 * shape.halfLength))


def test_the_viewer_configs_name_topics_the_bag_has():
    import yaml
    from test_viewer_configs import LAYOUT, RVIZ, layout_topics, rviz_topics
    out, _ = _quick()
    have = {t["topic_metadata"]["name"] for t in yaml.safe_load(
        (out / "bags" / "e2_iv" / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]["topics_with_message_count"] if t["message_count"] > 0}
    assert layout_topics(json.loads(LAYOUT.read_text())) <= have
    assert rviz_topics(yaml.safe_load(RVIZ.read_text())) <= have


def test_metrics_match_the_bag_read_independently():
    """max |τ̇| and the E1 force excess recomputed from the raw bag with the mcap reader."""
    out, doc = _quick()
    for key in ("e2_i", "e1_baseline", "e1_mpc"):
        msgs = _read_mcap(out / "bags" / key, (contract.EFFORT_COMMANDS, contract.CONTACT_WRENCH,
                                               contract.FORCE_LIMIT_PREVIEW))
        cmds = commands_by_stamp(msgs[contract.EFFORT_COMMANDS])
        ticks = sorted(k for k in cmds if k < 6_500_000_000)
        tau = np.array([cmds[k][0] for k in ticks])
        t = np.array(ticks) * 1e-9
        rate = np.abs(np.diff(tau, axis=0)).max(axis=1) / 1e-3
        assert np.all(np.diff(ticks) == 1_000_000)          # no tick missing
        expected = rate[t[1:] >= 1.0 - 1e-9].max()
        assert _rate(doc, key) == pytest.approx(expected, rel=1e-9), key
        if key.startswith("e1"):
            force = {stamp_ns(m.header.stamp): m.wrench.force.z for _, m in msgs[contract.CONTACT_WRENCH]}
            previews = sorted((stamp_ns(m.header.stamp), m) for _, m in msgs[contract.FORCE_LIMIT_PREVIEW])
            starts = [p[0] for p in previews]

            def f_max(ns):   # zero-order hold of the latest preview's breakpoints
                stamp, msg = previews[np.searchsorted(starts, ns, side="right") - 1]
                value = None
                for pt in msg.points:
                    if stamp + stamp_ns(pt.time_from_start) <= ns:
                        value = pt.positions[0]
                return value
            excess = max(force[k] - f_max(k - 1_000_000) for k in ticks[1:] if k >= 1e9)
            assert doc["rows"][key]["metrics"]["max_force_above_fmax"] == pytest.approx(excess, abs=1e-9)


def test_e2_torque_rate_ordering():
    """Table I on its E2 (the sphere lands on the tool at 3.8 s), over ROS: (i) > (ii) > (iii) >
    (iv) in max |τ̇|, each at least 5 % below the one before; (i) / (iv) ≥ 95; (iv) ≤ 1000 N m/s;
    the peaks at the approach (from the smoothed sphere's arrival to the raw jump), not at the
    release at 5.8 s; and the report's targets say the same."""
    _, doc = _quick()
    i, ii, iii, iv = (_rate(doc, k) for k in rows.TABLE_I.keys[:4])
    assert ii <= 0.95 * i and iii <= 0.95 * ii and iv <= 0.95 * iii, (i, ii, iii, iv)
    assert i >= 95 * iv and iv <= analysis.TAU_DOT_YARDSTICK, (i, iv)
    for key in rows.TABLE_I.keys[:4]:
        assert 2.3 <= doc["rows"][key]["metrics"]["peak_tau_dot_time"] <= 3.8 + 1e-9, key
    met = {t["name"]: t["ok"] for t in doc["targets"] if t["name"].startswith("E2:")}
    # the distance and QP targets need the floor row too, which the quick job does not run
    # (test_e2_never_touches_the_real_obstacle checks them on (i)-(iv))
    assert [ok for name, ok in met.items() if "distance" not in name and "QP" not in name] \
        == [True, True, True], doc["targets"]
    assert all(ok is not False for ok in met.values()), doc["targets"]


@pytest.mark.parametrize("key", ["e2_i", "e2_ii", "e2_iii", "e2_iv"])
def test_e2_never_touches_the_real_obstacle(key):
    _, doc = _quick()
    m = doc["rows"][key]["metrics"]
    assert m["min_obstacle_distance"] >= 0.0
    assert m["qp_failures"] == m["slack_uses"] == m["safe_commands"] == 0


def test_e1_force_limit_and_torque_rate():
    """After smoothing the contact force never exceeds the original f_max by more than 0.5 N,
    and max |τ̇| is at least 20 times lower than the min-jerk baseline."""
    _, doc = _quick()
    assert doc["rows"]["e1_mpc"]["metrics"]["max_force_above_fmax"] <= 0.5
    assert _rate(doc, "e1_baseline") >= 20.0 * _rate(doc, "e1_mpc")
    met = {t["name"]: t["ok"] for t in doc["targets"]}
    assert met["E1: contact force above the original f_max ≤ 0.5 N (MPC)"] is True


def test_in_process_gives_the_same_metrics(tmp_path):
    out, doc = _quick()
    records, interrupted = runs.run_rows([rows.ROW_BY_KEY[k] for k in EQUAL_ROWS],
                                                tmp_path, in_process=True, quick=True,
                                                progress=False)
    assert not interrupted and all(r.status == "ok" for r in records)
    an = report.write_report(tmp_path, records, quick=True)
    for key in EQUAL_ROWS:
        ros, inproc = doc["rows"][key]["metrics"], an[key].metrics
        assert inproc["source"] == "in-process"
        for name, value in ros.items():
            if name in NOT_COMPARED:
                continue
            if value is None:
                assert inproc[name] is None, (key, name)
            else:
                assert inproc[name] == pytest.approx(value, rel=1e-9, abs=1e-12), (key, name)


# -- Ctrl-C ----------------------------------------------------------------------------------------
def test_ctrl_c_keeps_what_finished(spawn, tmp_path):
    proc = spawn([*JOB, "--in-process", "--results", str(tmp_path), "--rows",
                  "e1_baseline,e1_mpc,e2_i", "--duration", "1.5", "--no-progress"])
    assert wait_for(lambda: (tmp_path / "runs" / "e1_baseline.json").exists(), 120)
    proc.send_signal(signal.SIGINT)
    text, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130, text
    runs = sorted(p.stem for p in (tmp_path / "runs").glob("*.json"))
    assert runs[0] == "e1_baseline" and "e2_i" not in runs, runs
    series = sorted(p.stem for p in (tmp_path / "series").glob("*.npz"))
    assert series == runs                                 # nothing half-made is left
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert set(doc["rows"]) == set(runs) and doc["rows"]["e1_baseline"]["status"] == "ok"
    assert "baseline" in (tmp_path / "table.md").read_text()


# -- pure pieces -----------------------------------------------------------------------------------
def test_rows_are_the_papers():
    """The parameters each node gets for each row (through run_config, which refuses a misspelt
    name) are the paper's: E1 W = 1e-3, R = 1e-6, Q = I; E2 N_T = 1.5 s and α/β = 1e5, 1e5, 1e3."""
    def params(key):
        row = rows.ROW_BY_KEY[key]
        return node_parameters(scenario_for_run(row.scenario), row.sets, row.method)

    for key in ("e1_baseline", "e1_mpc"):
        c = params(key)["whole_body_controller"]
        assert (c["min_jerk_weight"], c["regularization"]) == (1e-3, 1e-6)
        assert c["weight_position"] == c["weight_orientation"] == c["weight_force"] == 1.0
        assert c["task_mode"] == "force"
    assert params("e1_baseline")["constraint_smoother"]["method"] == "none"
    assert params("e1_mpc")["constraint_smoother"]["method"] == "mpc"
    for key, method, ratio in (("e2_ii", "mpc", 1e5), ("e2_iii", "mpc_dynamic", 1e5),
                               ("e2_iv", "mpc_dynamic", 1e3)):
        s = params(key)["constraint_smoother"]
        assert s["method"] == method and s["preview_horizon"] == 1.5
        assert s["alpha"] / s["beta"] == pytest.approx(ratio)
    assert params("e2_i")["constraint_smoother"]["method"] == "none"
    for table in rows.E2_TABLES:
        floor = rows.ROW_BY_KEY[table.keys[-1]]
        sc = scenario_for_run(floor.scenario)
        assert len(set(map(tuple, sc.obstacles[0].schedule.values))) == 1   # never moves
        # the floor row is its table's task: the same controller and obstacle, never moving
        base = scenario_for_run(table.scenario)
        assert sc.controller == base.controller and sc.smoother == base.smoother
        assert sc.obstacles[0].schedule.values[0] == pytest.approx(base.obstacles[0].schedule.values[0])
    # every row of one scenario (E1; each E2 table with its floor) runs the same controller
    for family in [{"e1_force.yaml"}, *({t.scenario, t.floor_scenario} for t in rows.E2_TABLES)]:
        ctrl = [{k: v for k, v in params(r.key)["whole_body_controller"].items()
                 if k != "scenario_file"} for r in rows.ROWS if r.scenario in family]
        assert len(ctrl) >= 5 and all(c == ctrl[0] for c in ctrl), family
    methods = {r.method for r in rows.ROWS if r.role == "alternative"}
    assert methods == {"linear_ramp", "quintic", "ruckig", "lowpass"}


def test_set_arguments_round_trip():
    sets = {"smoother": {"alpha": 1e3, "obstacle_formulation": "sphere", "obstacle_sides": [-1, -1, 1]},
            "controller": {"contact_normals": [0.0, 0.0, 1.0], "lockstep": True}}
    args = runs._set_args(sets)
    assert parse_sets(args[1::2]) == sets


def _series(t, tau, f_max, force_z):
    K = len(t)
    log = ControllerLog(t=t, solve_time=np.full(K, 1e-4), slack_max=np.zeros(K),
                        status=["solved"] * K, fallback=["none"] * K,
                        hard_failures=np.zeros(K), slack_used=np.zeros(K), safe_commands=np.zeros(K),
                        lockstep_misses=np.zeros(K, bool), every_tick=True)
    return RunSeries("in-process", "synthetic", 1e-3, t, tau, np.zeros((K, 7)), np.zeros((K, 7)),
                     np.column_stack([np.zeros(K), np.zeros(K), force_z]), ("contact_normal",),
                     f_max[:, None], f_max[:, None], (), np.zeros((K, 0, 3)), np.zeros((K, 0, 3)),
                     np.zeros((K, 0)), log)


def test_force_excess_compares_with_the_limit_of_the_step_it_acted_in(tmp_path):
    """The force measured at t_k acted during step k-1: a drop of f_max at t_k is not a violation
    by the force of the step before it; one more step at the old force is."""
    dt = 1e-3
    t = np.round(np.arange(0, 3.0, dt), 9)
    f_max = np.where(t < 2.0, 16.0, 0.0)
    params = node_parameters(scenario_for_run("e1_force.yaml"))   # contact normal +z
    tau = np.zeros((len(t), 7))
    force = np.where(t <= 2.0, 16.0, 0.0)          # still 16 N at the sample t = 2.0 (step 1.999)
    m = analysis.run_metrics(_series(t, tau, f_max, force), params, None, np.zeros((len(t), 3)))
    assert m["max_force_above_fmax"] == pytest.approx(0.0)
    force = np.where(t <= 2.001, 16.0, 0.0)        # also during the step from 2.0: 16 N too many
    m = analysis.run_metrics(_series(t, tau, f_max, force), params, None, np.zeros((len(t), 3)))
    assert m["max_force_above_fmax"] == pytest.approx(16.0)
    s = _series(t, tau, f_max, force)
    s.save(tmp_path / "s.npz")
    back = RunSeries.load(tmp_path / "s.npz")
    assert np.array_equal(back.f_max, s.f_max) and back.controller.status == s.controller.status


def test_counters_count_the_window_only():
    t = np.arange(0, 10) * 0.5                      # samples at 0, 0.5, ..., 4.5 s
    c = np.array([0, 1, 1, 2, 2, 2, 3, 3, 5, 5], float)   # cumulative
    log = ControllerLog(t, np.zeros(10), np.zeros(10), [""] * 10, [""] * 10, c, c, c,
                        np.zeros(10, bool), False)
    assert log.count_since("hard_failures", 1.0) == 5 - 1       # after the sample at 0.5 s
    assert log.count_since("hard_failures", 1.0, 3.0) == 3 - 1
    assert log.count_since("hard_failures", 0.0) == 5


def test_readme_shows_the_committed_results(tmp_path):
    """README's results section is results/table.md (what `make demo` wrote), and the figures it
    shows exist."""
    from conftest import REPO
    table, readme = REPO / "results" / "table.md", REPO / "README.md"
    if not table.exists():
        pytest.skip("no results/table.md (run `make demo`)")
    copy = tmp_path / "README.md"
    copy.write_text(readme.read_text())
    assert report.sync_readme(table, copy) is False, \
        "README's results section differs from results/table.md: " \
        "python -m smooth_constraint_control.study.report --readme results"
    assert "(results/fig11_e2_path.png)" in readme.read_text()
    study = (REPO / "docs" / "study.md").read_text()
    for name in ("fig09_10_e1_force.png", "fig11_e2_path.png", "fig12_e2_rows.png", "fig_methods.png",
                 "fig_sweep.png", "fig11_e2panda_path.png", "fig12_e2panda_rows.png"):
        assert f"(../results/{name})" in study and (REPO / "results" / name).is_file(), name


def test_the_docs_count_the_runs():
    """docs/study.md's main-job section gives the number of runs and their sim seconds as the
    rows are."""
    from conftest import REPO
    total = sum(rows.scenario_duration(r, quick=False) for r in rows.ROWS)
    assert f"The {len(rows.ROWS)} runs are {total:g} sim s" in (REPO / "docs" / "study.md").read_text()


def test_a_rerun_writes_the_same_table_and_metrics(tmp_path):
    """Two runs of the same row differ in wall-clock values only: table.md, metrics.json and the
    README section made from them are the same files; the wall-clock values go to timing.json."""
    texts = []
    for n in range(2):
        out = tmp_path / f"run{n}"
        records, _ = runs.run_rows([rows.ROW_BY_KEY["e2_iv"]], out, in_process=True,
                                   duration=1.2, progress=False)
        report.write_report(out, records)
        texts.append(((out / "table.md").read_bytes(), (out / "metrics.json").read_bytes()))
        timing = json.loads((out / "timing.json").read_text())["e2_iv"]
        assert timing["wall_time"] > 0 and timing["controller_solve"]["count"] > 0
    assert texts[0] == texts[1]
    doc = json.loads(texts[0][1])
    assert "controller_solve" not in doc["rows"]["e2_iv"]["metrics"]
    assert "wall_time" not in doc["rows"]["e2_iv"]


def test_a_rerun_whose_numbers_agree_keeps_the_committed_files(tmp_path):
    """What is committed is what any machine reproduces: a metrics.json whose numbers are within
    report.AGREEMENT_* of a rerun's (another machine's last digits) is kept, and its table.md with
    it; the rerun's own digits go to metrics.this_machine.json. A number further off, a changed
    count or code hash, and the files are written."""
    records, _ = runs.run_rows([rows.ROW_BY_KEY["e2_iv"]], tmp_path, in_process=True,
                               duration=1.2, progress=False)
    report.write_report(tmp_path, records, say=lambda _m: None)
    machine = (tmp_path / report.MACHINE_METRICS).read_text()
    assert (tmp_path / "metrics.json").read_text() == machine
    doc = json.loads(machine)
    m = doc["rows"]["e2_iv"]["metrics"]
    assert isinstance(m["max_abs_tau_dot"], float) and m["max_abs_tau_dot"] > 1.0

    def committed(change):
        d = json.loads(machine)
        change(d["rows"]["e2_iv"]["metrics"])
        (tmp_path / "metrics.json").write_text(json.dumps(d, indent=1) + "\n")
        (tmp_path / "table.md").write_text("the committed table\n")
        return (tmp_path / "metrics.json").read_text()

    said = []
    other = committed(lambda m: m.update(max_abs_tau_dot=m["max_abs_tau_dot"] * (1 + 1e-12)))
    report.write_report(tmp_path, records, say=said.append)
    assert (tmp_path / "metrics.json").read_text() == other, "agreeing numbers: kept"
    assert (tmp_path / "table.md").read_text() == "the committed table\n"
    assert (tmp_path / report.MACHINE_METRICS).read_text() == machine
    assert len(said) == 1 and "kept" in said[0] and "max_abs_tau_dot" in said[0], said
    for change in (lambda m: m.update(max_abs_tau_dot=m["max_abs_tau_dot"] * (1 + 1e-6)),
                   lambda m: m.update(qp_failures=m["qp_failures"] + 1)):
        committed(change)
        report.write_report(tmp_path, records, say=said.append)
        assert (tmp_path / "metrics.json").read_text() == machine, "a real difference: written"
        assert (tmp_path / "table.md").read_text() != "the committed table\n"
    d = json.loads(machine)
    d["rows"]["e2_iv"]["code"] = "another code"
    (tmp_path / "metrics.json").write_text(json.dumps(d))
    report.write_report(tmp_path, records, say=said.append)
    assert (tmp_path / "metrics.json").read_text() == machine


def test_largest_difference_compares_numbers_only_and_counts_exactly():
    a = {"x": [1.0, 2.0, float("nan")], "n": 3, "s": "ok", "b": True, "none": None}
    assert report.largest_difference(a, json.loads(json.dumps(a)))[0] == 0.0
    near = report.largest_difference({"x": 1000.0}, {"x": 1000.0 + 1e-8})
    assert near[0] <= 1.0 and near[1] == pytest.approx(1e-8) and near[2] == "x"
    assert report.largest_difference({"x": 1000.0}, {"x": 1000.1})[0] > 1.0
    for b in ({"n": 4}, {"n": 3.0001}, {"s": "no"}, {"b": False}, {"x": [1.0]},
              {"x": float("inf")}, {"none": 0.0}):
        key = next(iter(b))
        assert report.largest_difference({key: a.get(key, 1.0)}, b) is None or \
            report.largest_difference({key: a.get(key, 1.0)}, b)[0] > 1.0, b
    assert report.largest_difference({"x": 1}, {"y": 1}) is None


def test_check_says_which_rows_are_missing_or_partial(tmp_path, capsys):
    records, _ = runs.run_rows([rows.ROW_BY_KEY["e2_iv"]], tmp_path, in_process=True,
                               duration=1.2, progress=False)
    report.write_report(tmp_path, records, say=lambda _m: None)
    assert report.main(["--check", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "e2_iv: 1.2 s, not the scenario's 8.0 s" in out
    assert "e2_i: missing" in out and "e1_baseline: missing" in out
    assert report.main(["--check", str(tmp_path / "nothing")]) == 1


def test_a_partial_run_goes_to_results_partial(tmp_path):
    """--rows of some rows (or --duration, --set) without --results never writes over the full
    results in results/: it goes to results/partial, and says so."""
    import subprocess
    proc = subprocess.run([*JOB, "--in-process", "--rows", "e2_iv", "--duration", "1.2",
                           "--no-figures", "--no-progress"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "a partial run: its results go to results/partial" in proc.stdout
    assert (tmp_path / "results" / "partial" / "metrics.json").is_file()
    assert not (tmp_path / "results" / "metrics.json").exists()


def test_a_figure_redrawn_to_the_same_picture_is_left_alone(tmp_path):
    from smooth_constraint_control.study import plotting
    path = tmp_path / "f.png"

    def draw(y):
        fig, ax = plotting.plt.subplots(figsize=(4, 3))
        ax.plot([0.0, 1.0, 2.0], y)
        return plotting.save(fig, path)

    draw([0.0, 0.3, 1.0])
    first = path.read_bytes()
    mtime = path.stat().st_mtime_ns
    draw([0.0, 0.3 + 1e-6, 1.0])             # a vertex 2e-4 px away: other bytes, the same picture
    assert path.read_bytes() == first and path.stat().st_mtime_ns == mtime
    draw([0.0, 0.31, 1.0])                   # 2 px away: another picture, written
    assert path.read_bytes() != first
