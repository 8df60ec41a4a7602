"""Every benchmark in one run: results/bench.json and a markdown table (``make bench``).

Sections, each measured in this one run so that ratios compare like with like on this shared
machine (the load average is recorded at the start and the end of each section):

- ``controller``: benchmarks/controller_tick.py — the tick with every constraint (E2, E1), its
  parts, and its floors in the same loop (Pinocchio/coal calls alone, OSQP alone on the same QP);
  the last E2 QP is saved (``QPProblem.save``) and re-solved from the file (``saved_qp``);
- ``obstacles``: benchmarks/controller_obstacles.py — the tick with 1, 4, 16, 64 obstacles,
  feasible, on the arm (the relaxed QP every tick) and far (the broad phase), each next to the
  floor of its library calls;
- ``peers``: benchmarks/peers.py — ours against the qpsolvers controllers and TSID, interleaved;
- ``smoother``: benchmarks/smoother_tick.py (and smoother_methods.py) when present;
- ``sim``: benchmarks/sim_step.py — ``mj_step`` alone, the node's step, with serialization;
- ``closed_loop_in_process``: ``run_in_process`` of E2 with MPC smoothing, real-time factor;
- ``closed_loop_ros``: ``run_system`` of E2 over ROS in lockstep with the recorder; real-time
  factor, and skipped / late ticks from the sim's final summary and from the bag;
  ``closed_loop_ros_composed``: the same with the four nodes in one process (``--composed``);
- ``system_rate``: benchmarks/system_rate.py — every configuration (in process, four processes
  with and without the recorder, composed; real-time mode; the bare two-process and
  timer-loop floors);
- ``targets``: each benchmark target with the measured value and whether it is met.

    .venv/bin/python benchmarks/bench.py [--quick] [--skip-ros] [--tsid-python PY]

``--quick`` uses few repetitions and a 1 s closed loop (the smoke test); numbers from it are not
meant to be read. The table is also written into docs/bench.md between its markers (unless
``--no-doc``).
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

import controller_obstacles  # noqa: E402
import controller_tick  # noqa: E402
import floors  # noqa: E402
import peers  # noqa: E402
import sim_step  # noqa: E402
import system_rate  # noqa: E402
from timing import fmt, machine, sim_summary  # noqa: E402

DOC = REPO / "docs" / "bench.md"
BEGIN, END = "<!-- bench:begin -->", "<!-- bench:end -->"
TSID_PYTHON_DEFAULT = REPO / "benchmarks" / ".venv-tsid" / "bin" / "python"


def _section(results: dict, name: str, fn, *args, **kwargs) -> None:
    """results[name] = fn(...) with the load before/after and the wall time; an exception is
    recorded as {'error': ...} so one failing benchmark does not lose the others."""
    load0, t0 = os.getloadavg(), time.perf_counter()
    try:
        out = fn(*args, **kwargs)
    except Exception as exc:  # noqa: BLE001 - recorded in the JSON and the table
        out = {"error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()[-3000:]}
    if not isinstance(out, dict):
        out = {"value": out}
    out["section"] = {"wall_s": time.perf_counter() - t0, "loadavg_before": list(load0),
                      "loadavg_after": list(os.getloadavg())}
    results[name] = out
    print(f"[bench] {name}: {out['section']['wall_s']:.1f} s"
          + (f" ERROR {out['error']}" if "error" in out else ""), file=sys.stderr, flush=True)


# -- sections -----------------------------------------------------------------------------------------
def controller_section(repetitions: int, qp_file: Path) -> dict:
    out = controller_tick.measure(repetitions, save_qp=qp_file)
    out["saved_qp"] = floors.saved_qp(qp_file, repetitions=max(repetitions // 4, 50))
    return out


def peers_section(repetitions: int, tsid_python: str | None) -> dict:
    """In this interpreter when tsid imports here, else under ``tsid_python`` if it exists (the
    whole comparison, ours included, then runs there, still in one process)."""
    here = peers.tsid_available()
    if not here:
        return peers.compare(repetitions)
    py = Path(tsid_python) if tsid_python else TSID_PYTHON_DEFAULT
    if py.exists():
        res = peers.compare_in(str(py), repetitions)
        if "error" not in res:
            res["tsid_in_main_venv"] = here
            return res
        why = res["error"]
    else:
        why = f"no tsid interpreter at {py}"
    res = peers.compare(repetitions, with_tsid=False)
    for name in ("tsid_solver", "tsid"):
        res["missing"][name] = f"import tsid here: {here}; separate venv: {why}"
    return res


def _call_measure(module, repetitions: int):
    """module.measure / module.run_all with the repetitions (or a quick flag) if the module has
    one (smoother_tick.py has neither: its printed table is read)."""
    for name in ("measure", "run_all"):
        fn = getattr(module, name, None)
        if callable(fn):
            params = inspect.signature(fn).parameters
            kwargs = {}
            for key in ("repetitions", "ticks", "n"):
                if key in params:
                    kwargs[key] = repetitions
                    break
            if "quick" in params:
                kwargs["quick"] = repetitions < 200
            return fn(**kwargs)
    return None


def smoother_section(repetitions: int, quick: bool) -> dict:
    """benchmarks/smoother_tick.py (owned by the smoother's helper): its numbers if it has a
    function returning them, else its printed table; smoother_methods.py's printed table."""
    out = {}
    for stem, args in (("smoother_tick", ["--quick", "--N", "50"] if quick else []),
                       ("smoother_methods", ["--duration-scale", "0.1"] if quick else [])):
        path = HERE / f"{stem}.py"
        if not path.exists():
            out[stem] = {"error": f"{path.name} not present"}
            continue
        try:
            module = importlib.import_module(stem)
            numbers = _call_measure(module, repetitions) if stem == "smoother_tick" else None
        except Exception as exc:  # noqa: BLE001
            numbers = None
            out[f"{stem}_import_error"] = f"{type(exc).__name__}: {exc}"
        if isinstance(numbers, dict):
            out[stem] = numbers
            continue
        proc = subprocess.run([sys.executable, str(path), *args], capture_output=True, text=True,
                              timeout=1800, cwd=REPO)
        text = "\n".join(ln for ln in proc.stdout.splitlines()
                         if not ln.startswith("Polishing not needed"))   # OSQP's polish notes
        out[stem] = {"returncode": proc.returncode, "stdout": text[-6000:],
                     "stderr": proc.stderr[-2000:] if proc.returncode else ""}
        if stem == "smoother_tick":
            out[stem]["default"] = smoother_default_rows(text)
    return out


def smoother_default_rows(text: str) -> dict:
    """{"N=50": {"median_ms", "p99_ms"}, ...} of the smoother's default configuration (force MPC
    and obstacle QP both ``banded``) from smoother_tick.py's printed table (| N | force form | obstacle
    QP | tick median [ms] | tick p99 [ms] | ...)."""
    rows = {}
    for ln in text.splitlines():
        cells = [c.strip() for c in ln.strip().strip("|").split("|")]
        if len(cells) >= 5 and cells[0].isdigit() and cells[1:3] == ["banded", "banded"]:
            try:
                rows[f"N={cells[0]}"] = {"median_ms": float(cells[3]), "p99_ms": float(cells[4])}
            except ValueError:
                continue
    return rows


def in_process_section(duration: float | None) -> dict:
    from smooth_constraint_control.system.closed_loop import run_in_process
    from smooth_constraint_control.contract.scenario_file import read_scenario_header
    from timing import stats
    sc = read_scenario_header("e2_obstacle.yaml")
    sim_s = sc.duration if duration is None else min(duration, sc.duration)
    t0 = time.perf_counter()
    run_in_process("e2_obstacle.yaml", method="mpc", duration=sc.dt)   # the set-up, one step
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    rec = run_in_process("e2_obstacle.yaml", method="mpc", duration=duration)
    wall = time.perf_counter() - t0
    fallbacks = [f for f in rec.controller_fallback if f != "none"]
    loop = max(wall - setup, 1e-9)
    return {"scenario": sc.name, "method": "mpc", "sim_s": sim_s, "wall_s": wall,
            "setup_s": setup, "loop_wall_s": loop, "real_time_factor": sim_s / loop,
            "real_time_factor_with_setup": sim_s / wall, "steps": len(rec.t),
            "controller_solve": stats(rec.controller_solve_time),
            "smoother_mpc_step": stats(rec.smoother_solve_time),
            "controller_fallbacks": len(fallbacks), "rejected": rec.meta.get("rejected"),
            "hold_steps": rec.meta.get("hold_steps")}


def executor_section(n: int) -> dict:
    """benchmarks/executor_roundtrip.py: the two-process hop with each rclpy executor."""
    import random
    import executor_roundtrip
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 100)))
    return {kind: executor_roundtrip.measure(kind, n) for kind in ("single", "events")}


def ros_section(duration: float | None, composed: bool = False) -> dict:
    """E2 over ROS: ``run_system`` (recorder, smoother, controller, sim in lockstep), MPC on;
    four processes, or (``composed``) the four nodes in one process (system/container.py)."""
    import random
    from smooth_constraint_control.contract import topics
    from smooth_constraint_control.system.launcher import run_system
    # an own ROS domain (as the tests' conftest), so other runs on this machine do not cross-talk
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 100)))
    with tempfile.TemporaryDirectory(prefix="bench_ros_") as tmp:
        bag = Path(tmp) / "bag"
        t0 = time.perf_counter()
        res = run_system("e2_obstacle.yaml", method="mpc", bag=bag, log_dir=Path(tmp) / "logs",
                         duration=duration, composed=composed)
        wall_total = time.perf_counter() - t0
        summary = sim_summary(res.logs.get("sim_bridge") or res.logs["container"])
        counts = system_rate.bag_counts(bag) if (bag / "metadata.yaml").exists() else {}
        logs_tail = {} if res.ok else {n: Path(p).read_text(errors="replace")[-1500:]
                                       for n, p in res.logs.items()}
    steps = int(summary.get("step", round(res.sim_time * 1000)))
    cmd = counts.get(topics.EFFORT_COMMANDS, 0)
    skipped = int(summary.get("hold_steps", 0)) + int(summary.get("watchdog_engagements", 0))
    return {"scenario": "e2_obstacle", "method": "mpc",
            "processes": "container (all four nodes)" if composed else
            "sim_bridge, constraint_smoother, whole_body_controller, recorder",
            "returncodes": res.returncodes,
            "problems": res.problems, "sim_s": res.sim_time, "wall_s": res.wall_time,
            "real_time_factor": res.real_time_factor, "wall_total_s": wall_total,
            "steps": steps, "sim_summary": summary, "bag_counts": counts,
            "skipped_ticks": skipped, "late_or_stale_commands": int(summary.get("stale_commands", 0)),
            "steps_without_command_in_bag": max(steps - cmd, 0), "logs_tail": logs_tail}


def _top(profile, n: int = 15) -> list[dict]:
    """The n functions with the largest cumulative time of a cProfile.Profile, as fractions."""
    import pstats
    st = pstats.Stats(profile)
    total = st.total_tt or 1.0
    rows = sorted(st.stats.items(), key=lambda kv: -kv[1][3])
    out = []
    for (file, line, func), (_cc, nc, tt, ct, _callers) in rows:
        if func in ("<module>", "<built-in method builtins.exec>") or "cProfile" in file:
            continue
        out.append({"function": f"{Path(file).name}:{line}({func})", "calls": nc,
                    "cumulative_fraction": ct / total, "own_fraction": tt / total})
        if len(out) >= n:
            break
    return out


def profile_section(duration: float) -> dict:
    """cProfile of the hot paths: 1000 E2 controller ticks, and ``duration`` s of the in-process
    E2 loop with MPC smoothing (the top functions by cumulative time, fractions of the total)."""
    import cProfile
    from smooth_constraint_control.system.closed_loop import run_in_process
    robot = peers.load_robot_model()
    cfg = peers.e2_config(robot)
    obstacles = peers.e2_obstacle(robot)
    limits = {"contact_normal": 50.0, "contact_total": 50.0}
    states = peers.closed_loop_states(robot, cfg, obstacles, limits, 1000)
    ctrl = peers.WholeBodyController(robot, cfg)
    ctrl.report_active = False      # as the node runs it (runtime.py)
    prof = cProfile.Profile()
    prof.enable()
    for t, q, qd, _ in states:
        ctrl.tick(t, q, qd, obstacles, limits)
    prof.disable()
    out = {"controller_tick": _top(prof)}
    prof = cProfile.Profile()
    prof.enable()
    run_in_process("e2_obstacle.yaml", method="mpc", duration=duration)
    prof.disable()
    out["closed_loop_in_process"] = _top(prof, 25)
    return out


# -- targets and table -------------------------------------------------------------------------------
def _get(d, *keys):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def targets(r: dict) -> list[dict]:
    """The benchmark targets (controller tick, smoother tick, real-time factors) with the measured value (None = not measured in this run)."""
    out = []

    def add(name, value, target, met):
        out.append({"target": name, "measured": value, "goal": target,
                    "met": None if value is None or target == "(info)" else bool(met)})

    v = _get(r, "obstacles", "feasible", "16", "tick", "p99_us")
    add("controller tick p99, 16 feasible obstacles [us]", v, "<= 300", v is not None and v <= 300)
    v = _get(r, "obstacles", "worst_p99_us")
    add("controller tick p99, worst of 1-64 obstacles feasible / on the arm (relaxed QP) / far "
        "[us]", v, "<= 1000", v is not None and v <= 1000)
    v = _get(r, "obstacles", "far_per_obstacle_us")
    add("controller tick: the cost of one far obstacle (64 far - 1 far) / 63 [us]", v, "(info)", True)
    ours = _get(r, "peers", "ours")
    e2 = _get(r, "controller", "E2")
    f = floor_of(e2)
    ratio = e2["tick"]["median_us"] / f if f else None
    add("controller tick E2 / its floor (Pinocchio/coal calls + DAQP, medians, same run)", ratio,
        "<= 1.5", ratio is not None and ratio <= 1.5)
    p99 = _get(r, "controller", "E2", "tick", "p99_us")
    add("controller tick p99 (E2, all constraints) [us]", p99, "<= 200", p99 is not None and p99 <= 200)
    tf = _get(r, "peers", "peers", "tsid")
    v = tf["ratio_ours_over_peer"]["median"] if tf else None
    add("ours / TSID formulation (C++ end to end, no obstacle row), median", v, "<= 4",
        v is not None and v <= 4)
    v = tsid_ratio(r, "ours:no_obstacle")
    add("ours without the obstacle rows / TSID formulation, median", v, "<= 4",
        v is not None and v <= 4)
    ts = _get(r, "peers", "peers", "tsid_solver")
    ratio = ts["ratio_ours_over_peer"]["median"] if ts else None
    add("controller tick <= 1.0x the TSID(-solver) peer (median ratio)", ratio, "<= 1.0",
        ratio is not None and ratio <= 1.0)
    add("controller tick median in the peer loop [us]", ours and ours["median_us"], "(info)", True)
    sim = r.get("sim", {})
    v = (sim["node_step"]["median_us"] / sim["mj_step"]["median_us"]) if "mj_step" in sim else None
    add("sim node step / mj_step (medians)", v, "<= 3", v is not None and v <= 3)
    st = _get(r, "smoother", "smoother_tick", "default") or _get(r, "smoother", "smoother_tick")
    p99s = _find_smoother_p99(st, 150)
    add("smoother tick p99 at N = 150 [ms] (smoother_tick.py)", p99s, "<= 2",
        p99s is not None and p99s <= 2.0)
    loop = _get(r, "closed_loop_in_process", "smoother_mpc_step", "p99_us")
    loop = None if loop is None else loop / 1000.0
    add("smoother MPC step in the E2 loop (N = 150, 3 obstacle axes) p99 [ms]", loop, "<= 2",
        loop is not None and loop <= 2.0)
    g = _find_smoother_growth(st)
    add("smoother tick growth N = 50 -> 300 (median ratio)", g, "<= 7", g is not None and g <= 7)
    rtf = _get(r, "closed_loop_in_process", "real_time_factor")
    add("in-process E2 closed loop, MPC on: real-time factor", rtf, ">= 5", rtf is not None and rtf >= 5)
    rr = _get(r, "closed_loop_ros", "real_time_factor")
    sk = _get(r, "closed_loop_ros", "skipped_ticks")
    add("over ROS, lockstep, 3 nodes + recorder: real-time factor", rr, ">= 1", rr is not None and rr >= 1)
    add("over ROS: skipped ticks", sk, "0", sk is not None and sk == 0)
    return out


def floor_of(c: dict | None):
    """The floor of a controller_tick configuration [us]: Pinocchio/coal calls + the solver alone
    (medians of the same run)."""
    if not c or "floor_pinocchio" not in c:
        return None
    solver = c["floor_osqp"] if c.get("solver") == "osqp" else c["floor_daqp"]
    return c["floor_pinocchio"]["median_us"] + solver["median_us"]


def tsid_ratio(r: dict, name: str):
    """Median of a peer row over the TSID formulation's median (same peer loop)."""
    p, t = _get(r, "peers", "peers", name), _get(r, "peers", "peers", "tsid")
    return p["median_us"] / t["median_us"] if p and t else None


def _find_smoother_p99(st, n: int):
    """p99 [ms] of the smoother tick at horizon N from smoother_tick's numbers, if it gave any in
    a recognisable shape ({..., 'N=150' or 150: {..., 'p99_ms' | 'p99_us' | 'p99'}})."""
    if not isinstance(st, dict):
        return None
    best = None
    for key, v in _walk(st):
        if str(n) in key and isinstance(v, dict):
            for k2, scale in (("p99_ms", 1.0), ("p99_us", 1e-3), ("p99_s", 1e3)):
                if isinstance(v.get(k2), (int, float)):
                    val = v[k2] * scale
                    best = val if best is None else max(best, val)
    return best


def _find_smoother_growth(st):
    if not isinstance(st, dict):
        return None
    med = {}
    for key, v in _walk(st):
        if isinstance(v, dict):
            for n in (50, 300):
                if re.search(rf"(^|\D){n}(\D|$)", key):
                    for k2, scale in (("median_ms", 1.0), ("median_us", 1e-3), ("median_s", 1e3)):
                        if isinstance(v.get(k2), (int, float)):
                            med[n] = max(med.get(n, 0.0), v[k2] * scale)
    return med[300] / med[50] if 50 in med and 300 in med and med[50] > 0 else None


def _walk(d, prefix=""):
    for k, v in d.items():
        key = f"{prefix}/{k}"
        yield key, v
        if isinstance(v, dict):
            yield from _walk(v, key)


def table(r: dict) -> str:
    """The markdown table of a results dict (bench.json)."""
    again = "".join(f" Section {name} measured again {m['time']} (np.eye(7) {m['np_eye7_us']:.2f} µs)."
                    for name, m in r.get("measured_again", {}).items())
    L = [f"Measured {r['machine_start']['time']}, load average {_load(r)}, np.eye(7) "
         f"{r['machine_start']['np_eye7_us']:.2f} µs (an idle desktop: ≈ 0.5 µs).{again}", "",
         "| what | median / p99 [µs] | floor (same run) | median / p99 [µs] | overhead over the floor |",
         "|---|---|---|---|---|"]
    for cfg in ("E2", "E2/python-update", "E2/numpy", "E1", "E2/osqp"):
        c = _get(r, "controller", cfg)
        if not c or "tick" not in c:
            continue
        osqp_cfg = cfg.endswith("osqp")
        solver = "OSQP" if osqp_cfg else "DAQP"
        tick, pf = c["tick"], c["floor_pinocchio"]
        of = c["floor_osqp"] if osqp_cfg else c["floor_daqp"]
        floor = pf["median_us"] + of["median_us"]
        path = ("compiled + native update" if c.get("native_update") else "compiled") \
            if c.get("compiled") else "NumPy"
        oc = c.get("floor_osqp_c" if osqp_cfg else "floor_daqp_c")
        over_c = (f" ({tick['median_us'] / (pf['median_us'] + oc['median_us']):.2f}× over the "
                  f"solver's C timers)" if oc else "")
        L.append(f"| controller tick {cfg} ({path} path) | {fmt(tick)} | Pinocchio/coal calls "
                 f"+ {solver} alone | {pf['median_us']:.1f} + {of['median_us']:.1f} = {floor:.1f} | "
                 f"{tick['median_us'] / floor:.2f}×{over_c} |")
        L.append(f"| ↳ model update (RobotState.update) {cfg} | {fmt(c['model_update'])} | Pinocchio/"
                 f"coal calls of it | {fmt(pf)} (computeAllTerms {c['floor_dynamics']['median_us']:.1f}, "
                 f"coal result reads {c['floor_reads']['median_us']:.1f}) "
                 f"| {c['model_update']['median_us'] / pf['median_us']:.2f}× |")
        if c.get("native_update") and "floor_native" in c:
            nf = c["floor_native"]
            L.append(f"| ↳ the same library calls in the native update's one C call {cfg} | "
                     f"{fmt(nf)} | (the floor without bindings: tick / (this + the solver's C "
                     f"timers)) | - | {tick['median_us'] / (nf['median_us'] + oc['median_us']):.2f}× |")
        L.append(f"| ↳ QP build (build_qp, without the solve) {cfg} | {fmt(c['qp_build'])} | - | - | - |")
        if osqp_cfg:
            floor_what = (f"OSQP update + solve (C timers) | {fmt(of)} "
                          f"({c['floor_osqp_c']['median_us']:.1f})")
            ratio = c['solve']['median_us'] / of['median_us']
        elif oc and c.get("native_daqp"):   # the solve inside the compiled build: DAQP's C timers
            floor_what = (f"daqp.solve, the same call (its C timers) | {fmt(of)} "
                          f"({oc['median_us']:.1f})")
            ratio = c['solve']['median_us'] / oc['median_us']
        else:
            floor_what = f"daqp.solve, the same call | {fmt(of)}"
            ratio = c['solve']['median_us'] / of['median_us']
        label = ("solve (DAQP's C function in the compiled build; its C timers)"
                 if c.get("native_daqp") else f"solve ({solver.capitalize()}Solver.solve)")
        L.append(f"| ↳ {label} {cfg} | {fmt(c['solve'])} | {floor_what} | {ratio:.2f}× |")
    sq = _get(r, "controller", "saved_qp")
    if sq and "cold" in sq:
        L.append(f"| saved E2 QPProblem re-solved (n = {sq['n']}, m = {sq['m']}) | cold "
                 f"{fmt(sq['cold'])} | warm | {fmt(sq['warm'])} | - |")
    s = r.get("sim", {})
    if "mj_step" in s:
        for k, label in (("world_step", "SimWorld.step"), ("node_step", "sim node step"),
                         ("node_step_serialized", "sim node step + serialization"),
                         ("robot_markers", "sim /robot_markers, every 33rd step")):
            if k not in s:
                continue
            L.append(f"| {label} ({s['scenario']}) | {fmt(s[k])} | mj_step alone | "
                     f"{fmt(s['mj_step'])} | {s[k]['median_us'] / s['mj_step']['median_us']:.1f}× |")
    ob = r.get("obstacles", {})
    if "far" in ob:
        L += ["", "The tick against the number of obstacles (`benchmarks/controller_obstacles.py`, "
              f"{ob['repetitions']} ticks each, in turns of {ob['block']}):", "",
              *controller_obstacles.table(ob)]
    elif "error" in ob:
        L += ["", f"obstacles: error: {ob['error'][:200]}"]
    p = r.get("peers", {})
    if "ours" in p:
        L += ["", f"Peers, same problem (E2 tick), taking turns in blocks of 50 ticks on the same "
              f"{p['repetitions']} closed-loop states ({p.get('machine', {}).get('executable', 'this interpreter')}):",
              "", peers.table(p)]
        L += ["", *side_by_side(r)]
    L += ["", "| closed loop (E2, MPC smoothing) | sim s | wall s | real-time factor | skipped / late ticks |",
          "|---|---|---|---|---|"]
    ip = r.get("closed_loop_in_process", {})
    if "real_time_factor" in ip:
        L.append(f"| in process (run_in_process; wall minus its {ip['setup_s']:.1f} s set-up) | "
                 f"{ip['sim_s']:.1f} | {ip['loop_wall_s']:.1f} | {ip['real_time_factor']:.2f} | "
                 f"hold steps {ip['hold_steps']}, controller fallbacks {ip['controller_fallbacks']} |")
    if "smoother_mpc_step" in ip:
        L.append(f"| ↳ smoother MPC step inside it (N = 150, obstacle; median / p99 µs) | "
                 f"{fmt(ip['smoother_mpc_step'])} | | | |")
        L.append(f"| ↳ controller QP solve inside it (median / p99 µs) | "
                 f"{fmt(ip['controller_solve'])} | | | |")
    for key, how in (("closed_loop_ros", "four processes"),
                     ("closed_loop_ros_composed", "the four nodes in one process (--composed)")):
        ro = r.get(key, {})
        if "real_time_factor" in ro:
            L.append(f"| over ROS, lockstep, + recorder, {how} (run_system, from the first /clock) | "
                     f"{ro['sim_s']:.1f} | {ro['wall_s']:.1f} | {ro['real_time_factor']:.2f} | "
                     f"skipped {ro['skipped_ticks']}, stale {ro['late_or_stale_commands']}, "
                     f"steps without a command in the bag {ro['steps_without_command_in_bag']} |")
        elif "error" in ro:
            L.append(f"| over ROS, {how} | - | - | - | error: {ro['error'][:200]} |")
    ex = r.get("executor_roundtrip", {})
    if ex and "error" not in ex:
        L += ["", "Two-process rclpy round trip (`benchmarks/executor_roundtrip.py`), by the echo "
              "process's executor:", "", "| executor | replies | median / p99 [µs] |", "|---|---|---|"]
        for kind, v in ((k, ex[k]) for k in ("single", "events") if k in ex):
            val = (f"{v['median_us']:.0f} / {v['p99_us']:.0f}" if "median_us" in v
                   else v.get("result", "-"))
            L.append(f"| {kind} | {v.get('replies', 0)} | {val} |")
    sr = r.get("system_rate", {})
    if "lockstep_real_time_factor" in sr:
        L += ["", "The system's rate, every configuration in one run (`benchmarks/system_rate.py`; "
              "the floor: `benchmarks/floor_loop.py`):", "", system_rate.table(sr)]
    elif "error" in sr:
        L += ["", f"system rate: error: {sr['error'][:200]}"]
    sm = r.get("smoother", {})
    for stem in ("smoother_tick", "smoother_methods"):
        v = sm.get(stem)
        if not isinstance(v, dict):
            continue
        if "stdout" in v:
            L += ["", f"`benchmarks/{stem}.py` (printed, exit {v['returncode']}):", "", "```",
                  v["stdout"].rstrip(), "```"]
        elif "error" in v:
            L += ["", f"`benchmarks/{stem}.py`: {v['error']}"]
        else:
            L += ["", f"`benchmarks/{stem}.py` numbers: see results/bench.json (smoother.{stem})"]
    prof = r.get("profile", {})   # the first PROFILE_ROWS here, all of them in results/bench.json
    for key, label in (("controller_tick", "controller tick (1000 E2 ticks)"),
                       ("closed_loop_in_process", "in-process E2 loop")):
        rows = prof.get(key)
        if rows:
            L += ["", f"cProfile, {label}: cumulative / own share of the total", "",
                  "| function | calls | cumulative | own |", "|---|---|---|---|"]
            L += [f"| `{x['function']}` | {x['calls']} | {100 * x['cumulative_fraction']:.0f} % | "
                  f"{100 * x['own_fraction']:.0f} % |" for x in rows[:PROFILE_ROWS]]
    L += ["", "| benchmark target | goal | measured | met |", "|---|---|---|---|"]
    for t in r.get("targets", []):
        v = t["measured"]
        v = "not measured" if v is None else (f"{v:.3g}" if isinstance(v, float) else str(v))
        met = {True: "yes", False: "**no**", None: "-"}[t["met"]]
        L.append(f"| {t['target']} | {t['goal']} | {v} | {met} |")
    return "\n".join(L)


#: the sections of a run, in their order (main's plan)
SECTIONS = ("controller", "obstacles", "peers", "smoother", "sim", "closed_loop_in_process",
            "closed_loop_ros", "closed_loop_ros_composed", "executor_roundtrip", "system_rate",
            "profile")

#: rows of each cProfile table in docs/bench.md (results/bench.json keeps the whole list)
PROFILE_ROWS = 8


def side_by_side(r: dict) -> list[str]:
    """The E2 tick, its floor and TSID in one table: controller_tick's loop (floor, stages) and
    the peer loop (ours, its variants, TSID on the same states)."""
    L = ["| E2 tick, side by side | median / p99 [µs] | / its floor | / TSID formulation |",
         "|---|---|---|---|"]
    e2, tsid = _get(r, "controller", "E2"), _get(r, "peers", "peers", "tsid")
    f = floor_of(e2)
    if e2 and f:
        L.append(f"| floor: Pinocchio/coal calls + daqp.solve (controller_tick loop) | {f:.1f} | 1 | "
                 f"{f / tsid['median_us']:.2f} |" if tsid else f"| floor | {f:.1f} | 1 | - |")
        for name in ("model_update", "qp_build", "solve"):
            L.append(f"| ↳ stage {name} | {fmt(e2[name])} | - | - |")
        L.append(f"| ours, controller_tick loop | {fmt(e2['tick'])} | {e2['tick']['median_us'] / f:.2f} | "
                 + (f"{e2['tick']['median_us'] / tsid['median_us']:.2f} |" if tsid else "- |"))
    rows = [("ours (peer loop)", _get(r, "peers", "ours"))] + [
        (n, _get(r, "peers", "peers", n)) for n in ("ours:numpy", "ours:no_obstacle", "tsid_solver",
                                                   "tsid")]
    for name, v in rows:
        if v:
            L.append(f"| {name} | {v['median_us']:.1f} / {v['p99_us']:.1f} | - | "
                     + (f"{v['median_us'] / tsid['median_us']:.2f} |" if tsid else "- |"))
    return L


def _load(r: dict) -> str:
    a, b = r["machine_start"]["loadavg"], r["machine_end"]["loadavg"]
    return f"{a[0]:.2f} at the start, {b[0]:.2f} at the end (1-min, 2 cores)"


def write_doc(text: str, path: Path = DOC) -> None:
    """Replace the text between the markers of docs/bench.md (appended if absent)."""
    block = f"{BEGIN}\n{text}\n{END}"
    doc = path.read_text() if path.exists() else "# Benchmarks\n\n"
    if BEGIN in doc and END in doc:
        doc = doc[:doc.index(BEGIN)] + block + doc[doc.index(END) + len(END):]
    else:
        doc = doc.rstrip() + "\n\n" + block + "\n"
    path.write_text(doc)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="few repetitions (smoke test)")
    ap.add_argument("--repetitions", type=int, default=None, help="ticks per timing (default 3000)")
    ap.add_argument("--skip-ros", action="store_true", help="leave out the over-ROS closed loop")
    ap.add_argument("--skip-closed-loop", action="store_true", help="leave out both closed loops")
    ap.add_argument("--tsid-python", default=None,
                    help=f"interpreter of a venv where tsid works (default {TSID_PYTHON_DEFAULT})")
    ap.add_argument("--out", default=str(REPO / "results" / "bench.json"))
    ap.add_argument("--no-doc", action="store_true", help="do not update docs/bench.md")
    ap.add_argument("--profile", action="store_true",
                    help="also cProfile the controller tick and the in-process loop (hot paths)")
    ap.add_argument("--render", action="store_true",
                    help="measure nothing: write docs/bench.md's tables from --out (a bench.json)")
    ap.add_argument("--only", default=None, metavar="SECTION[,SECTION]",
                    help="measure these sections again into --out's results (the others kept), "
                         "then write the targets and the tables; sections: " + ", ".join(SECTIONS))
    args = ap.parse_args(argv)
    out = Path(args.out)
    if args.render:
        write_doc(table(json.loads(out.read_text())))
        return 0
    reps = args.repetitions or (30 if args.quick else 3000)
    duration = 0.5 if args.quick else None
    out.parent.mkdir(parents=True, exist_ok=True)
    plan = {   # section: (function, args, kwargs, measured in a whole run)
        "controller": (controller_section, (reps, out.with_name("bench_qp.npz")), {}, True),
        "obstacles": (controller_obstacles.measure, (max(reps // 2, 30), 10 if args.quick else 300),
                      {}, True),
        "peers": (peers_section, (reps, args.tsid_python), {}, True),
        "smoother": (smoother_section, (max(reps // 10, 5), args.quick), {}, True),
        "sim": (sim_step.measure, (reps,), {}, True),
        "closed_loop_in_process": (in_process_section, (duration,), {}, not args.skip_closed_loop),
        "closed_loop_ros": (ros_section, (duration,), {},
                            not (args.skip_closed_loop or args.skip_ros)),
        "closed_loop_ros_composed": (ros_section, (duration,), {"composed": True},
                                     not (args.skip_closed_loop or args.skip_ros)),
        "executor_roundtrip": (executor_section, (100 if args.quick else 2000,), {},
                               not args.skip_ros),
        "system_rate": (system_rate.measure, (0.5 if args.quick else 3.0, 1 if args.quick else 3),
                        {}, not args.skip_ros),
        "profile": (profile_section, (0.3 if args.quick else 2.0,), {}, args.profile),
    }
    assert list(plan) == list(SECTIONS)
    if args.only:
        only = args.only.split(",")
        unknown = sorted(set(only) - set(plan))
        if unknown:
            ap.error(f"--only {','.join(unknown)}: not a section ({', '.join(SECTIONS)})")
        r = json.loads(out.read_text())
        for name in only:
            fn, a, kw, _ = plan[name]
            _section(r, name, fn, *a, **kw)
            r.setdefault("measured_again", {})[name] = machine()
    else:
        r = {"command": " ".join([Path(sys.executable).name, *sys.argv]), "repetitions": reps,
             "quick": args.quick, "machine_start": machine()}
        for name, (fn, a, kw, wanted) in plan.items():
            if wanted:
                _section(r, name, fn, *a, **kw)
    if not args.only:
        r["machine_end"] = machine()
    r["targets"] = targets(r)
    out.write_text(json.dumps(r, indent=1, default=float))
    text = table(r)
    print(text)
    if not args.no_doc and not args.quick:
        write_doc(text)
    print(f"\nwritten: {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
