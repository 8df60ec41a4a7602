"""Time one whole_body_controller tick (model update, QP build, solve) with every constraint present.

Configurations (:data:`CONFIGS`) on the KUKA LWR 4+ from the E1/E2 start q0, each with every
constraint of the QP in its structure (equation of motion, rigid contact, torque, joint position
and velocity limits, obstacle avoidance, contact force bound, a coupled force bound):

- ``E2``: motion mode, sinusoid tracking, the sphere obstacle 5 cm from the path (its rows active,
  about 10 robot primitives inside the activation distance), the default path (compiled when
  numba is installed, with the native model update when its extension is built),
  ``qp_solver: daqp``;
- ``E2/python-update``: the compiled path with the model update by Pinocchio's Python calls
  (``native=False``): what the native update (native_update.py) gains;
- ``E2/numpy``: the same with the NumPy reference path (``compiled=False``): what the tick costs
  with Python/NumPy alone, the benchmark that motivates the compiled path;
- ``E1``: force mode, rigid contact and force bound active, the same obstacle nearby;
- ``E2/osqp``: E2 with ``qp_solver: osqp``.

The state follows a Pinocchio forward-dynamics closed loop (so warm starts are realistic). Prints
the median and p99 of the tick (wall time, and the CPU time of the thread, which leaves out the
time the process waits for a core on a loaded machine), of its stages timed again on the same
state right after the tick (``model_update`` = ``RobotState.update``, ``qp_build`` =
``WholeBodyController.build_qp`` without the solve; ``solve`` = the tick's own solver time: on
the compiled path DAQP's C function is called inside the build, and its time is DAQP's own
timers, set-up + solve), and of its floors
measured in the same loop (benchmarks/floors.py): the Pinocchio/coal calls of ``RobotState.update``
alone (``floor_pinocchio``, coal's result reads included; ``floor_reads`` = those reads alone,
``floor_dynamics`` = ``computeAllTerms`` alone; ``floor_native``: the same library calls made
by the native update's one C call, through ctypes, the floor without any binding; 0 where it is
not built), DAQP alone on the tick's own call
(``floor_daqp``: ``daqp.solve``'s wall time; ``floor_daqp_c``: DAQP's own timers in it), OSQP alone on the tick's own QP (``floor_osqp``: update + solve through the
extension; ``floor_osqp_c``: OSQP's C timers), all wall time. :func:`measure` returns the
statistics (bench.py).

    .venv/bin/python benchmarks/controller_tick.py [--repetitions 2000] [--config E2 ...]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
from floors import DaqpFloor, OsqpFloor, PinocchioFloor  # noqa: E402
from timing import calibration_us, stats  # noqa: E402

from smooth_constraint_control.models.robot_model import load_robot_model  # noqa: E402
from whole_body_controller.bound_inputs import ObstacleState  # noqa: E402
from whole_body_controller.config import ControllerConfig  # noqa: E402
from whole_body_controller.controller import TickContext, WholeBodyController  # noqa: E402

PARTS = ("tick", "tick_cpu", "model_update", "qp_build", "solve", "floor_pinocchio",
         "floor_reads", "floor_dynamics", "floor_native", "floor_osqp", "floor_osqp_c",
         "floor_daqp", "floor_daqp_c")
#: the configurations measured: name -> (task mode, qp_solver, compiled: None = if numba is
#: there, native model update where built)
CONFIGS = {"E2": ("motion", "daqp", None, True),
           "E2/python-update": ("motion", "daqp", None, False),
           "E2/numpy": ("motion", "daqp", False, False),
           "E1": ("force", "daqp", None, True), "E2/osqp": ("motion", "osqp", None, True)}

Q0 = np.array([0.0, -0.6, 0.0, 1.5, 0.0, -1.0416, 0.0])


def _config(mode: str, solver: str = "daqp") -> ControllerConfig:
    return ControllerConfig(task_mode=mode, coupled_bound_matrix=[1.0],
                            coupled_bound_ids=["contact_total"], qp_solver=solver,
                            obstacle_ids=["obstacle_1"], obstacle_radii=[0.05])


def run(mode: str, repetitions: int, save_qp: str | Path | None = None,
        solver: str = "daqp", compiled: bool | None = None,
        native: bool = True) -> dict[str, np.ndarray]:
    """Samples [µs] of every part of PARTS over ``repetitions`` ticks of the closed loop; the last
    tick's QPProblem is saved to ``save_qp`` if given (``QPProblem.save``)."""
    robot = load_robot_model()
    ctrl = WholeBodyController(robot, _config(mode, solver), compiled=compiled, native=native)
    ctrl.report_active = False     # as the node runs it (runtime.py): the set only when published
    pin_floor, osqp_floor = PinocchioFloor(ctrl.state), OsqpFloor(ctrl)
    daqp_floor = DaqpFloor(ctrl)
    floor_failures = 0
    m = robot.model
    d = m.createData()
    pin.framesForwardKinematics(m, d, Q0)
    tip = d.oMf[m.getFrameId(robot.tip_frame)].translation.copy()
    obstacle = {"obstacle_1": ObstacleState(tip + np.array([0.0, 0.12, 0.0]), np.zeros(3),
                                            np.zeros(3), 0.05, 0.0)}
    limits = {"contact_normal": 50.0, "contact_total": 50.0}
    q, qd = Q0.copy(), np.zeros(7)
    times = {part: [] for part in PARTS}
    centres = {"obstacle_1": obstacle["obstacle_1"].centre}
    for k in range(repetitions):
        t = k * 1e-3
        c0 = time.thread_time()
        res = ctrl.tick(t, q, qd, obstacle, limits)
        times["tick_cpu"].append(time.thread_time() - c0)
        times["tick"].append(res.tick_time)
        times["solve"].append(res.solve_time)
        # floors, on this tick's own QP and state (not counted in "tick")
        wall, c_time, ok = osqp_floor.time(ctrl.problem)
        floor_failures += not ok
        times["floor_osqp"].append(wall)
        times["floor_osqp_c"].append(c_time)
        wall, c_time, ok = daqp_floor.time(ctrl.problem)
        floor_failures += not ok
        times["floor_daqp"].append(wall)
        times["floor_daqp_c"].append(c_time)
        if save_qp is not None and k == repetitions - 1:
            Path(save_qp).parent.mkdir(parents=True, exist_ok=True)
            ctrl.problem.save(save_qp)
        all_calls, dynamics, reads = pin_floor.time(q, qd, centres)
        times["floor_pinocchio"].append(all_calls)
        times["floor_dynamics"].append(dynamics)
        times["floor_reads"].append(reads)
        # stages: the same steps timed separately on the same state (not counted in "tick")
        # (the build alone: DAQP's C call, which the compiled build makes too, unbound for it)
        native, ctrl.solver.native = ctrl.solver.native, None
        t0 = time.perf_counter()
        ctrl.state.update(q, qd, centres, {"obstacle_1": 0.05})
        t1 = time.perf_counter()
        ctrl.build_qp(t, obstacle, limits)
        t2 = time.perf_counter()
        ctrl.solver.native = native
        times["model_update"].append(t1 - t0)
        times["qp_build"].append(t2 - t1)
        # the native update's C call alone, on the state just written (the same inputs)
        call = ctrl.state.native._call if ctrl.state.native is not None else None
        t0 = time.perf_counter()
        if call is not None:
            call()
        times["floor_native"].append(time.perf_counter() - t0 if call is not None else 0.0)
        if mode == "force":
            # rigid normal contact: Pinocchio's constrained forward dynamics
            fid = m.getFrameId(robot.tip_frame)
            pin.forwardKinematics(m, d, q, qd, np.zeros(7))
            pin.computeJointJacobians(m, d, q)
            Jn = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[2:3]
            g = np.array([pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED).linear[2]])
            qdd = pin.forwardDynamics(m, d, q, qd, res.tau, Jn, g)
        else:
            qdd = pin.aba(m, d, q, qd, res.tau)
        qd = qd + 1e-3 * qdd
        q = q + 1e-3 * qd
    out = {k: np.array(v) * 1e6 for k, v in times.items()}
    out["fallbacks"] = ctrl.counters.hard_failures
    out["floor_failures"] = floor_failures
    out["active_rows"] = len(ctrl.last_active_set())
    out["compiled"] = ctrl.compiled is not None
    out["native_daqp"] = ctrl.solver.native is not None     # the solve inside the compiled build
    out["native_update"] = ctrl.state.native is not None
    return out


def measure(repetitions: int = 2000, save_qp: str | Path | None = None) -> dict:
    """{config: {part: stats, 'fallbacks', 'floor_failures', 'active_rows'}} for E2 and E1."""
    out = {}
    for name, (mode, solver, compiled, native) in CONFIGS.items():
        r = run(mode, repetitions, save_qp if name == "E2" else None, solver, compiled, native)
        out[name] = {part: stats(r[part] * 1e-6) for part in PARTS}
        out[name].update(fallbacks=int(r["fallbacks"]), floor_failures=int(r["floor_failures"]),
                         active_rows=int(r["active_rows"]), compiled=bool(r["compiled"]),
                         native_daqp=bool(r["native_daqp"]),
                         native_update=bool(r["native_update"]), solver=solver)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repetitions", type=int, default=2000, help="ticks per configuration")
    parser.add_argument("--config", nargs="*", default=list(CONFIGS), choices=list(CONFIGS),
                        help="configurations to run (default: all)")
    args = parser.parse_args(argv)
    print(f"machine calibration: np.eye(7) takes {calibration_us():.2f} µs (a fraction of a µs on an "
          f"idle desktop; the tick scales with it)")
    print(f"whole_body_controller tick, {args.repetitions} ticks per configuration [µs]")
    print(f"{'config':<16} {'part':<15} {'median':>9} {'p99':>9}")
    for name in args.config:
        mode, solver, compiled, native = CONFIGS[name]
        r = run(mode, args.repetitions, solver=solver, compiled=compiled, native=native)
        for part in PARTS:
            v = r[part]
            print(f"{name:<16} {part:<15} {np.median(v):9.1f} {np.percentile(v, 99):9.1f}")
        floor = np.median(r["floor_pinocchio"]) + np.median(r["floor_osqp" if solver == "osqp"
                                                              else "floor_daqp"])
        floor_c = np.median(r["floor_pinocchio"]) + np.median(r["floor_osqp_c" if solver == "osqp"
                                                                else "floor_daqp_c"])
        print(f"{name:<16} compiled path {r['compiled']}, native update {r['native_update']}, "
              f"tick / floor (medians) "
              f"{np.median(r['tick']) / floor:.2f}; over the solver's own C timers "
              f"{np.median(r['tick']) / floor_c:.2f}")
        if r["native_update"]:
            lib = np.median(r["floor_native"]) + np.median(r["floor_daqp_c" if solver == "daqp"
                                                             else "floor_osqp_c"])
            print(f"{name:<16} tick / the libraries' own work (native update's C call + the "
                  f"solver's C timers) {np.median(r['tick']) / lib:.2f}")
        print(f"{name:<16} hard QP failures {r['fallbacks']}, active rows at the end "
              f"{r['active_rows']}, floor solver failures {r['floor_failures']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
