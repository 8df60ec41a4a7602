"""DAQP's C function called on fixed buffers (qp_support.daqp_native, and from the compiled QP
build: whole_body_controller.compiled.daqp_solve) against ``daqp.solve``, DAQP's Python
interface: the same x, λ, exit flag and iterations bit for bit, on random QPs with equality rows
and warm starts, on the controller's saved QP, and along the controller's closed loop (the
compiled build with the C call against the same build with daqp.solve)."""

from __future__ import annotations

from pathlib import Path

import daqp
import numpy as np
import pinocchio as pin
import pytest

from controller_helpers import DT, Q0, lwr, tip_pose
from smooth_constraint_control.qp_support import daqp_native, daqp_sense
from test_controller_compiled import LIMITS, _config, _obstacle
from whole_body_controller.controller import WholeBodyController

pytestmark = pytest.mark.skipif(not daqp_native.available(),
                                reason="the installed daqp is not a version daqp_native knows")

SETTINGS = dict(iter_limit=1000, primal_tol=1e-9)
SAVED_QP = Path(__file__).resolve().parents[1] / "results" / "bench_qp.npz"


def _buffers(H, f, A, upper, lower, sense):
    """The QP copied into fresh fixed buffers, with x and λ, and its NativeQP."""
    bufs = [np.ascontiguousarray(a, dtype=float).copy() for a in (H, f, A, upper, lower)]
    s = np.ascontiguousarray(sense, dtype=np.intc).copy()
    x, lam = np.empty(A.shape[1]), np.empty(A.shape[0])
    return bufs, s, x, lam, daqp_native.NativeQP(*bufs, s, x, lam, SETTINGS)


def _random_qp(rng, n=12, m=30, n_eq=4):
    L = rng.normal(size=(n, n))
    H = L @ L.T + n * np.eye(n)
    A = rng.normal(size=(m, n))
    x0 = rng.normal(size=n)
    mid = A @ x0
    lower, upper = mid - rng.uniform(0.0, 1.0, m), mid + rng.uniform(0.0, 1.0, m)
    lower[:n_eq] = upper[:n_eq] = mid[:n_eq]          # equality rows (x0 stays feasible)
    lower[n_eq:n_eq + 3] = -1e30                      # one-sided rows
    sense = np.where(lower == upper, daqp_sense.EQUALITY, 0).astype(np.intc)
    return H, rng.normal(size=n) * 10.0, A, upper, lower, sense


def _same_as_daqp_solve(H, f, A, upper, lower, sense):
    (Hb, fb, Ab, ub, lb), s, x, lam, nat = _buffers(H, f, A, upper, lower, sense)
    flag = nat.solve()
    x_ref, _fval, flag_ref, info = daqp.solve(Hb, fb, Ab, ub, lb, s.copy(), **SETTINGS)
    assert flag == flag_ref
    assert nat.result.iter == info["iterations"]
    if flag == daqp_sense.OPTIMAL:      # (DAQP leaves x and λ unwritten otherwise)
        assert x.tobytes() == x_ref.tobytes()
        assert lam.tobytes() == info["lam"].tobytes()
    return flag, lam


def test_random_qps_cold_and_warm_equal_daqp_solve():
    rng = np.random.default_rng(3)
    solved = 0
    for _ in range(40):
        H, f, A, upper, lower, sense = _random_qp(rng)
        flag, lam = _same_as_daqp_solve(H, f, A, upper, lower, sense)
        if flag == daqp_sense.OPTIMAL:
            solved += 1
            warm = np.where(sense == daqp_sense.EQUALITY, sense, daqp_sense.active_set(lam))
            _same_as_daqp_solve(H, f + rng.normal(size=f.shape) * 0.1, A, upper, lower, warm)
    assert solved >= 30     # the comparison covered optimal solutions, warm-started ones too


def _compact_solve(compiled, H, f, A, upper, lower, warm):
    """The compiled build's solve: daqp_prepare, daqp_compact (the rows with a finite bound) and
    daqp_solve on a NativeQP over the compact buffers; (x, λ over all rows, exit flag, iters)."""
    m, n = A.shape
    flat = np.concatenate([H.ravel(), f, A.ravel()])
    lu = np.array([lower, upper])
    lu_clip, sense, base = np.empty((2, m)), np.zeros(m, np.intc), np.zeros(m, np.intc)
    last = np.ascontiguousarray(warm if warm is not None else np.zeros(m), dtype=np.intc).copy()
    A_c, lu_c, sense_c, lam_c = np.zeros((m, n)), np.empty((2, m)), np.zeros(m, np.intc), \
        np.empty(m)
    rows_c, x, lam = np.zeros(m, np.int64), np.empty(n), np.empty(m)
    Hb, fb = H.copy(), f.copy()
    nat = daqp_native.NativeQP(Hb, fb, A_c, lu_c[1], lu_c[0], sense_c, x, lam_c, SETTINGS)
    assert compiled.daqp_prepare(flat, lu, lu_clip, sense, base, last, warm is not None)
    compiled.daqp_compact(A, lu_clip, sense, A_c, lu_c, sense_c, rows_c, nat.problem_words)
    k = nat.problem_words[daqp_native.PROBLEM_M]
    assert k == np.count_nonzero((lower > -1e30) | (upper < 1e30))
    _ok, _solved, flag, iters, _s = compiled.daqp_solve(
        nat.pointers, nat.result_words, nat.problem_words, base, warm is not None, x, lam, last,
        sense_c, lam_c, rows_c)
    return x, lam, flag, iters


def test_the_c_call_on_the_rows_that_can_bind_equals_daqp_solve_on_all():
    """Rows bounded on neither side (eq. 8's pairs beyond the activation distance) left out of
    DAQP's problem (compiled.daqp_compact): the same x, λ (zero on those rows), exit flag and
    iterations as daqp.solve on every row, cold and warm, with the free rows among the others."""
    compiled = pytest.importorskip("whole_body_controller.compiled")
    rng = np.random.default_rng(11)
    solved = 0
    for _ in range(30):
        H, f, A, upper, lower, _sense = _random_qp(rng, m=60)
        free = rng.choice(np.arange(4, 60), size=35, replace=False)
        lower[free], upper[free] = -1e30, 1e30
        sense = np.where(lower == upper, daqp_sense.EQUALITY, 0).astype(np.intc)
        warm = None
        for _attempt in range(2):
            start = sense if warm is None else warm
            x, lam, flag, iters = _compact_solve(compiled, H, f, A, upper, lower, warm)
            want_x, _f, want_flag, info = daqp.solve(H.copy(), f.copy(), A.copy(), upper.copy(),
                                                     lower.copy(), start.copy(), **SETTINGS)
            assert flag == want_flag and iters == info["iterations"]
            if flag != daqp_sense.OPTIMAL:
                break
            solved += 1
            assert x.tobytes() == want_x.tobytes()
            assert lam.tobytes() == info["lam"].tobytes() and not lam[free].any()
            warm = np.where(sense == daqp_sense.EQUALITY, sense, daqp_sense.active_set(lam))
            f = f + rng.normal(size=f.shape) * 0.1
    assert solved >= 40


def test_an_infeasible_qp_gives_the_same_exit_flag():
    rng = np.random.default_rng(5)
    H, f, A, upper, lower, sense = _random_qp(rng, n_eq=0)
    A[1] = A[0]
    lower[0], upper[0] = 1.0, 2.0
    lower[1], upper[1] = 3.0, 4.0             # the same row in [1, 2] and in [3, 4]
    flag, _lam = _same_as_daqp_solve(H, f, A, upper, lower, sense)
    assert flag == -1


def test_the_controllers_saved_qp_equals_daqp_solve():
    saved = np.load(SAVED_QP)            # QPProblem.save of the benchmark's last E2 tick
    lower = np.clip(saved["l"], -1e30, 1e30)
    upper = np.clip(saved["u"], -1e30, 1e30)
    sense = np.where(lower == upper, daqp_sense.EQUALITY, 0).astype(np.intc)
    flag, _ = _same_as_daqp_solve(saved["P"], saved["q"], saved["A"], upper, lower, sense)
    assert flag == daqp_sense.OPTIMAL


def test_bad_buffers_and_settings_are_refused():
    rng = np.random.default_rng(1)
    H, f, A, upper, lower, sense = _random_qp(rng)
    x, lam = np.empty(A.shape[1]), np.empty(A.shape[0])
    with pytest.raises(ValueError, match="wrong shape"):
        daqp_native.NativeQP(H, f, A, upper[:-1].copy(), lower, sense, x, lam)
    with pytest.raises(ValueError, match="wrong shape"):
        daqp_native.NativeQP(np.asfortranarray(H[:, :-1])[:, :], f, A, upper, lower, sense, x, lam)
    with pytest.raises(ValueError, match="wrong shape"):
        daqp_native.NativeQP(H, f, A, upper, lower, sense.astype(np.int64), x, lam)
    with pytest.raises(ValueError, match="no setting 'bogus'"):
        daqp_native.NativeQP(H, f, A, upper, lower, sense, x, lam, {"bogus": 1.0})


@pytest.mark.parametrize("mode", ["motion", "force"])
def test_compiled_build_with_the_c_call_equals_it_with_daqp_solve(mode):
    """Two compiled controllers on the same closed-loop states (a sphere moving past the tool:
    its rows switch on and off), one solving inside the build (DAQP's C function), one with the
    C call unbound (the same build, then daqp.solve): bit-identical torques and iterations."""
    pytest.importorskip("numba")
    robot = lwr()
    cfg = _config(mode)
    a = WholeBodyController(robot, cfg, compiled=True)
    b = WholeBodyController(robot, cfg, compiled=True)
    assert a.solver.native is not None
    b.solver.native = None
    m, d = robot.model, robot.model.createData()
    q, qd = Q0.copy(), np.zeros(7)
    changes = 0
    for k in range(300):
        t = k * DT
        obstacles = _obstacle(robot, t, 0.12 if mode == "motion" else 0.25)
        ra, rb = a.tick(t, q, qd, obstacles, LIMITS), b.tick(t, q, qd, obstacles, LIMITS)
        assert ra.fallback == rb.fallback == "none", (k, ra.status, rb.status)
        assert ra.tau.tobytes() == rb.tau.tobytes(), k
        assert ra.iterations == rb.iterations, k
        assert a.last_active_set() == b.last_active_set(), k
        changes += ra.iterations > 1
        qdd = pin.aba(m, d, q, qd, ra.tau)
        if mode == "force":
            qdd[:] = 0.0
        qd = qd + DT * qdd
        q = q + DT * qd
    if mode == "motion":
        assert changes > 0     # the warm start was not always the solution's active set


def test_a_failed_c_solve_takes_the_relaxed_qp_as_daqp_solve_does():
    """After normal ticks (the compiled build solving), an obstacle 2 cm inside the tool: DAQP's
    C call finds the hard QP infeasible, the relaxed QP answers; the same status, slack and
    torques as the same controller with daqp.solve, and the next normal tick the same again."""
    pytest.importorskip("numba")
    robot = lwr()
    cfg = _config("motion")
    a = WholeBodyController(robot, cfg, compiled=True)
    b = WholeBodyController(robot, cfg, compiled=True)
    b.solver.native = None
    far = _obstacle(robot, 0.0, 0.5)
    inside = {"obstacle_1": type(far["obstacle_1"])(
        tip_pose(robot, Q0).translation + np.array([0.0, 0.05, 0.02]), np.array([0.0, -3.0, 0.0]),
        np.zeros(3), 0.05, 0.0)}
    qd = np.zeros(7)
    for k, obstacles in enumerate([far, far, far, inside, far]):
        ra, rb = (c.tick(k * DT, Q0, qd, obstacles, LIMITS) for c in (a, b))
        assert ra.fallback == rb.fallback and ra.status == rb.status, (k, ra.status, rb.status)
        assert ra.tau.tobytes() == rb.tau.tobytes(), k
        assert ra.slack_max == rb.slack_max
        if obstacles is inside:     # the failure came from the C call (its result struct)
            assert ra.fallback == "slack" and a.solver.native.result.exitflag < 0
    assert a.counters.hard_failures == 1 and a.counters.slack_used == 1
    assert ra.fallback == "none"


def test_one_struct_reused_after_a_failure_reports_what_daqp_solve_reports():
    """The same NativeQP (as the controller keeps it) solving a QP, then a nonconvex one on which
    DAQP stops early: exit flag, iterations and time as a fresh daqp.solve gives them (the
    result's values are zeroed before each call, not left from the last solve)."""
    rng = np.random.default_rng(8)
    H, f, A, upper, lower, sense = _random_qp(rng)
    (Hb, fb, Ab, ub, lb), s, x, lam, nat = _buffers(H, f, A, upper, lower, sense)
    assert nat.solve() == daqp_sense.OPTIMAL and nat.result.iter > 0
    Hb[:] = -np.eye(len(fb))
    flag = nat.solve()
    _x, _f, want_flag, info = daqp.solve(Hb, fb, Ab, ub, lb, s.copy(), **SETTINGS)
    assert flag == want_flag < 0
    assert nat.result.iter == info["iterations"]
    assert nat.result.solve_time == info["solve_time"] == 0.0


def test_the_self_check_and_the_kernels_finiteness_test():
    assert daqp_native.agrees_with_daqp_solve()
    compiled = pytest.importorskip("whole_body_controller.compiled")
    assert compiled._finite(np.array([1e200, -1e200, 1.0]))    # a sum of squares overflows
    assert not compiled._finite(np.array([1.0, np.nan]))
    assert not compiled._finite(np.array([np.inf, 1.0]))
