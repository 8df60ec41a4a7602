"""The smoother's MPCs against independent solutions: smoothness bounds derived here from the
weights and the model, closed-form least squares (numpy) when no constraint is active, constant
bounds staying constant, couplings at every 1 ms instant, both OSQP forms giving one plan, and the
reported fallback with a safe bound when the preview cannot be followed."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from constraint_smoother.solvers import banded_box_qp
from constraint_smoother.solvers import linear_mpc
from constraint_smoother.solvers import obstacle_qp
from constraint_smoother.conservativeness import force_violations, obstacle_violations
from constraint_smoother.force_limit_mpc import ForceLimitMpc
from constraint_smoother.obstacle_mpc import ObstacleMpc
from constraint_smoother.solvers.obstacle_qp import AxisQp
from constraint_smoother.solvers.osqp_problem import QpResult
from constraint_smoother.smoother import ConstraintSmoother, preview_of, run_force, run_obstacles
from smoother_helpers import smoother_config
from smooth_constraint_control.contract.bounds import ForceLimitPreview, ObstaclePreview

T = 0.01
DT = 1e-3


def eval_1ms(outputs, t_end, f):
    """f(output, t) at every 1 ms instant, from the latest output stamped <= t (the consumer)."""
    stamps = np.array([o.stamp for o in outputs])
    ts = np.round(np.arange(0.0, t_end - 1e-9, DT), 9)
    k = np.searchsorted(stamps, ts + 1e-12, side="right") - 1
    return ts, np.array([f(outputs[i], t) for i, t in zip(k, ts)])


# -- independent models (eq. 13 and eq. 16), built here --------------------------------------------
def force_lstsq(f0, ref, gamma):
    """argmin Σ_{j=1..N} (f_j - ref_j)² + γ Σ ḟ_j², f_{j+1} = f_j + ḟ_j T: (f_1..f_N, ḟ_0..ḟ_{N-1})."""
    N = len(ref)
    L = T * np.tril(np.ones((N, N)))
    M = np.vstack([L, np.sqrt(gamma) * np.eye(N)])
    u = np.linalg.lstsq(M, np.concatenate([ref - f0, np.zeros(N)]), rcond=None)[0]
    return f0 + L @ u, u


def triple_integrator():
    A = np.array([[1, T, T**2 / 2], [0, 1, T], [0, 0, 1.0]])
    B = np.array([T**3 / 6, T**2 / 2, T])
    return A, B


def obstacle_lstsq(x0, xm, a, alpha, beta):
    """argmin α Σ a_j (x_j - x^m_j)² + β Σ u_j² over jerks u (eq. 16-19): the states (N+1, 3), u."""
    A, B = triple_integrator()
    N = len(xm)
    Phi = np.zeros((N, 3))
    G = np.zeros((N, N))
    Ak = np.eye(3)
    for j in range(1, N + 1):
        Ak = A @ Ak
        Phi[j - 1] = Ak[0]
    for j in range(1, N + 1):                      # x_j = Phi_j x0 + Σ_{i<j} (A^{j-1-i} B)_0 u_i
        Ai = np.eye(3)
        for i in range(j - 1, -1, -1):
            G[j - 1, i] = (Ai @ B)[0]
            Ai = A @ Ai
    sw = np.sqrt(alpha * a)
    M = np.vstack([sw[:, None] * G, np.sqrt(beta) * np.eye(N)])
    rhs = np.concatenate([sw * (xm - Phi @ x0), np.zeros(N)])
    u = np.linalg.lstsq(M, rhs, rcond=None)[0]
    X = [np.asarray(x0, float)]
    for j in range(N):
        X.append(A @ X[-1] + B * u[j])
    return np.array(X), u


def eq21(xm, side, lam):
    y = -side * xm
    return (y.max() - y + lam) / (y.max() - y.min() + lam)


# -- smoothness: bounds from the weights ------------------------------------------------------------
def force_gain(gamma):
    """Infinite-horizon gain K of ḟ = -K e for the cost Σ e² + γ ḟ² with e_{k+1} = e_k + ḟ_k T:
    the scalar Riccati equation p²T² + pT² - γ = 0, K = (1 + p) T / ((1 + p) T² + γ)."""
    p = (-T**2 + np.sqrt(T**4 + 4 * gamma * T**2)) / (2 * T**2)
    return (1 + p) * T / ((1 + p) * T**2 + gamma)


def test_force_rate_stays_below_the_gain_times_the_step():
    """A drop and a rise of Δ: the smoothed rate stays below K·Δ (K from γ, above). The response
    to a rise is the causal LQ response (the bound forbids anticipating it), its largest rate is
    the first, K_N Δ ≤ K Δ (the finite-horizon gain grows to K with N); a drop is its time
    reverse. 1 % covers the start of the anticipation when the drop enters the horizon."""
    gamma, d1, d2 = 0.1, 38.0, 20.0
    st, sv = np.array([0.0, 2.0, 4.0]), np.array([[50.0], [50.0 - d1], [50.0 - d1 + d2]])
    s = ConstraintSmoother(smoother_config(method="mpc", gamma=gamma, preview_horizon=1.5))
    out = run_force(s, ("contact_normal",), st, sv, 6.0)
    ts, v = eval_1ms(out, 6.0, lambda o, t: o.at(t)[0][0])
    rate = np.abs(np.diff(v)) / DT
    bound = force_gain(gamma) * max(d1, d2)
    assert rate.max() <= 1.01 * bound
    assert rate.max() > 0.5 * bound                     # the bound is not vacuous
    assert np.abs(np.diff(v)).max() < 0.01 * d2         # no trace of the raw step in 1 ms
    assert force_violations(st, sv[:, 0], out, 6.0) == 0


def lq_step_jerk(alpha, beta, delta):
    """Largest jerk of the infinite-horizon LQ response (eq. 16, cost α e² + β u²) to a step Δ
    from rest: the response with no preview. With the step previewed the MPC spreads it."""
    A, B = triple_integrator()
    P = sla.solve_discrete_are(A, B[:, None], np.diag([alpha, 0, 0]), np.array([[beta]]))
    K = (B @ P @ A) / (beta + B @ P @ B)
    x, jerk = np.array([-delta, 0.0, 0.0]), []
    for _ in range(2000):
        u = -K @ x
        jerk.append(u)
        x = A @ x + B * u
    return np.abs(jerk).max()


@pytest.mark.parametrize("method, ratio", [("mpc", 1e5), ("mpc_dynamic", 1e5), ("mpc_dynamic", 1e3)])
def test_obstacle_jerk_stays_below_the_bounds_of_the_weights(method, ratio):
    """E2-like jumps toward the robot and away (Δ = 0.35 m). Two bounds from α, β, N:
    (1) rigorous: at the first tick after the jump away the plan 'stay' is feasible, so
    β u₀² ≤ J* ≤ α N Δ², |u| ≤ Δ √(αN/β), and the optimal cost does not grow afterwards;
    (2) the LQ response without preview (above), which the previewed MPC stays under."""
    delta, N = 0.35, 150
    c0, c1 = np.array([0.5, 0.4, 0.3]), np.array([0.5, 0.4 - delta, 0.3])
    st, sc = np.array([0.0, 2.5, 4.5]), np.array([c0, c1, c0])[:, None, :]
    sides = (-1.0, -1.0, 1.0)
    s = ConstraintSmoother(smoother_config(method=method, alpha=ratio, beta=1.0, preview_horizon=N * T,
                                          obstacle_sides=sides))
    out = run_obstacles(s, ("obstacle_1",), st, sc, 6.5)
    ts, x = eval_1ms(out, 6.5, lambda o, t: o.at(t)[0][0, 1])
    jerk = np.abs(np.diff(x, 3)) / DT**3
    assert jerk.max() <= delta * np.sqrt(ratio * N)
    assert jerk.max() <= lq_step_jerk(ratio, 1.0, delta)
    assert np.abs(np.diff(x)).max() < 0.01 * delta      # no trace of the raw step in 1 ms
    assert obstacle_violations(st, sc[:, 0], out, 6.5, sides=np.array(sides)) == 0
    assert not [e for e in s.pop_events() if "safe bound" in e or "continued" in e]


# -- against closed-form least squares --------------------------------------------------------------
@pytest.mark.parametrize("form", linear_mpc.FORMS)
def test_force_plan_is_the_least_squares_solution_when_no_bound_is_active(form):
    """From 20 N below a constant 40 N bound the plan rises without touching it: it is the
    unconstrained least-squares solution of eq. 14 (numpy lstsq), plan and rates."""
    N, gamma = 60, 0.1
    mpc = ForceLimitMpc(("f",), N, T, gamma, form=form)
    mpc.state = np.array([20.0])
    out, rep = mpc.step(ForceLimitPreview(0.0, ("f",), [0.0], [[40.0]]), 0.0)
    f, u = force_lstsq(20.0, np.full(N, 40.0), gamma)
    assert rep.status == "solved"
    assert np.all(f < 40.0 - 1e-3)                      # inactive indeed
    np.testing.assert_allclose(out.values[1:, 0], f, atol=1e-5)
    np.testing.assert_allclose(out.rates[:-1, 0], u, atol=1e-3)


def spline_points(x0, T=T):
    """Control points P_0..P_2 of the state x0 = (x, ẋ, ẍ) from x = (P0 + 4P1 + P2)/6,
    ẋ = (P2 - P0)/2T, ẍ = (P0 - 2P1 + P2)/T² (the uniform cubic B-spline at a knot)."""
    M = np.array([[1 / 6, 4 / 6, 1 / 6], [-1 / (2 * T), 0, 1 / (2 * T)], [1 / T**2, -2 / T**2, 1 / T**2]])
    return np.linalg.solve(M, x0)


@pytest.mark.parametrize("solver", obstacle_qp.SOLVERS)
@pytest.mark.parametrize("dynamic", [False, True])
def test_obstacle_plan_is_the_least_squares_solution_when_no_bound_is_active(solver, dynamic):
    """One axis, a moving start and a reference with a jump, bounds far away: the QP's plan, read
    as jerks (third differences of the control points / T³) and simulated with eq. 16, is the
    least-squares solution over jerk inputs of eq. 19 (eq. 20-21 with ``dynamic``)."""
    N, alpha, beta, side, lam = 80, 1e5, 1.0, -1.0, 0.01
    x0 = np.array([0.3, -0.2, 1.5])
    xm = np.where(np.arange(1, N + 1) < 40, 0.4, 0.1)
    a = eq21(xm, side, lam) if dynamic else np.ones(N)
    qp = AxisQp(N, (beta / alpha) / T**6, side, solver)
    res = qp.solve(spline_points(x0), xm, a, np.full(N, -1e3))
    X, u = obstacle_lstsq(x0, xm, a, alpha, beta)
    assert res.ok
    P = np.concatenate([spline_points(x0), res.x])
    jerk = (-P[:-3] + 3 * P[1:-2] - 3 * P[2:-1] + P[3:]) / T**3
    A, B = triple_integrator()
    Xq = [x0]
    for j in range(N):
        Xq.append(A @ Xq[-1] + B * jerk[j])
    np.testing.assert_allclose(np.array(Xq)[:, 0], X[:, 0], atol=1e-6)
    np.testing.assert_allclose(jerk, u, rtol=1e-3, atol=1e-2 * np.abs(u).max())


def test_sphere_centre_plan_is_the_least_squares_solution():
    """The sphere formulation's centre has no side constraint: its published plan (states at
    the knots) is the least-squares solution of eq. 19 on each axis."""
    N, alpha = 80, 1e5
    m = ObstacleMpc(0.05, N, T, alpha, 1.0, (-1, -1, 1), formulation="sphere")
    c0, c1 = np.array([0.5, 0.4, 0.3]), np.array([0.45, 0.1, 0.35])
    tabs, cents = np.array([0.0, 0.5]), np.array([c0, c1])
    m.step(tabs, cents, 0.0)                             # initialises at rest at c0
    out = m.step(tabs, cents, T)
    x0 = np.array([[out.positions[0, a], out.velocities[0, a], out.accelerations[0, a]] for a in range(3)])
    for a in range(3):
        xm = np.where(T * np.arange(2, N + 2) < 0.5 - 1e-9, c0[a], c1[a])
        X, _u = obstacle_lstsq(x0[a], xm, np.ones(N), alpha, 1.0)
        np.testing.assert_allclose(out.positions[:, a], X[:, 0], atol=1e-6)
        np.testing.assert_allclose(out.velocities[:, a], X[:, 1], atol=1e-4)


def test_constant_bound_with_zero_error_stays_constant():
    f_out = run_force(ConstraintSmoother(smoother_config(method="mpc", preview_horizon=0.5)), ("contact_normal",),
                      [0.0], [[30.0]], 2.0)
    assert max(abs(o.values[0, 0] - 30.0) for o in f_out) < 1e-9
    assert max(abs(o.rates[0, 0]) for o in f_out) < 1e-9
    for form in ("per_axis", "sphere"):
        c = np.array([[[0.5, -0.2, 0.3]]])
        s = ConstraintSmoother(smoother_config(method="mpc_dynamic", preview_horizon=0.5, obstacle_formulation=form))
        o_out = run_obstacles(s, ("obstacle_1",), [0.0], c, 2.0)
        # 1e-7 m: rounding of the banded / active-set solves (condition number ~1e9)
        assert max(np.abs(o.positions[0, 0] - c[0, 0]).max() for o in o_out) < 1e-7
        assert max(np.abs(o.velocities[0, 0]).max() + np.abs(o.accelerations[0, 0]).max()
                   for o in o_out) < 1e-5
        if form == "sphere":
            # the radius MPC (OSQP, eps 1e-6) sits on its bound r: within its tolerance
            assert max(abs(o.radii[0, 0] - 0.05) for o in o_out) < 1e-5


# -- couplings ---------------------------------------------------------------------------------------
def test_coupling_f1_plus_f2_below_f3_at_every_instant():
    """Bounds f1, f2, f3 with the row [1, 1, -1] (f̄1 + f̄2 ≤ f̄3 ≤ f3): at every 1 ms instant
    f̄1 + f̄2 ≤ f3 (raw) and each f̄i ≤ fi, on a schedule where the coupling binds."""
    ids = ("f1", "f2", "f3")
    st = np.array([0.0, 0.734, 1.5, 2.203, 3.0])
    sv = np.array([[20, 20, 60], [20, 20, 25], [30, 5, 25], [30, 30, 50], [10, 40, 45]], float)
    cfg = smoother_config(method="mpc", preview_horizon=0.5, force_bound_ids=ids, coupling_matrix=(1.0, 1.0, -1.0),
                          coupling_shape=(1, 3))
    out = run_force(ConstraintSmoother(cfg), ids, st, sv, 4.0)
    ts, v = eval_1ms(out, 4.0, lambda o, t: o.at(t)[0])
    raw = sv[np.searchsorted(st, ts, side="right") - 1]
    assert np.all(v[:, 0] + v[:, 1] <= raw[:, 2] + 1e-9)
    assert np.all(v <= raw + 1e-9) and np.all(v >= -1e-9)
    assert np.max(v[:, 0] + v[:, 1] - raw[:, 2]) > -0.05   # it binds
    for i in range(3):
        assert force_violations(st, sv[:, i], out, 4.0, col=i) == 0


# -- sparse and condensed ----------------------------------------------------------------------------
@pytest.mark.parametrize("n_bounds", [1, 2])
def test_banded_sparse_and_condensed_force_mpc_give_the_same_plan(n_bounds):
    """The three forms of eq. 14 (banded active set: exact; the OSQP forms: to their 1e-6
    tolerance) give the same plans, also for two independent bounds in one banded solve."""
    st = np.array([0.0, 1.0, 1.6, 2.5])
    sv = np.array([[50.0, 30.0], [12.0, 35.0], [16.0, 5.0], [0.0, 20.0]])[:, :n_bounds]
    ids = ("contact_normal", "second")[:n_bounds]
    forms = ("banded",) + linear_mpc.FORMS
    outs = [run_force(ConstraintSmoother(smoother_config(method="mpc", preview_horizon=0.6, force_form=f,
                                                        force_bound_ids=ids,
                                                        coupling_matrix=(0.0,) * n_bounds,
                                                        coupling_shape=(1, n_bounds))),
                      ids, st, sv, 3.0) for f in forms]
    for other in outs[1:]:
        for a, b in zip(outs[0], other):
            np.testing.assert_allclose(a.values, b.values, atol=1e-4)
    for i in range(n_bounds):
        assert force_violations(st, sv[:, i], outs[0], 3.0, col=i) == 0


@pytest.mark.parametrize("solver", ["banded", "daqp"])
@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_obstacle_qp_solution_satisfies_the_kkt_conditions_with_active_bounds(side, solver):
    """The per-axis QP with bounds that bind (the reference crosses to the robot's side): its
    solution is optimal by the KKT conditions, checked here with the cost built from eq. 16-19
    (positions and jerks from the control points) and the bound s·p ≥ b: feasibility,
    multipliers ≥ 0, stationarity, complementarity. The tolerance is rounding: the gradient sums
    terms of size ρ·|P| ≈ 1e7 · 0.3."""
    N, alpha, beta = 60, 1e5, 1.0
    x0 = np.array([0.3, 0.0, 0.0])
    xm = np.where(np.arange(1, N + 1) < 30, 0.3, 0.3 - side * 0.2)   # jumps toward the robot
    rho = (beta / alpha) / T**6
    qp = AxisQp(N, rho, side, solver)
    P0 = spline_points(x0)
    b = side * np.where(np.arange(N) < 26, 0.3, 0.3 - side * 0.2)     # s·p ≥ b (reached early)
    res = qp.solve(P0, xm, np.ones(N), b)
    assert res.ok
    p = res.x
    # the cost in the control points, built here: x_j = (P_j + 4P_{j+1} + P_{j+2})/6,
    # T³u_j = -P_j + 3P_{j+1} - 3P_{j+2} + P_{j+3}
    Fx, Fj = np.zeros((N, N + 3)), np.zeros((N, N + 3))
    for j in range(N):
        Fx[j, j + 1:j + 4] = [1 / 6, 4 / 6, 1 / 6]
        Fj[j, j:j + 4] = [-1, 3, -3, 1]
    Pall = np.concatenate([P0, p])
    grad = Fx[:, 3:].T @ (Fx @ Pall - xm) + rho * Fj[:, 3:].T @ (Fj @ Pall)
    slack = side * p - b
    lam = side * grad                       # ∇J = λ s (λ ≥ 0 on the bound s·p ≥ b)
    tol = 1e-11 * rho * np.abs(Pall).max() + 1e-9
    assert np.all(slack >= -1e-9)
    assert np.all(lam >= -tol)
    assert np.all(np.abs(lam * slack) <= tol)
    assert lam.max() > 1e3 * tol and np.any(slack < 1e-9)             # a bound is active
    assert np.abs(grad[slack > 1e-6]).max() <= tol                    # stationary off the bounds


# -- fallbacks ---------------------------------------------------------------------------------------
def test_force_drop_without_warning_falls_back_to_the_raw_bound():
    """A drop inside the first interval that no earlier preview showed: reported, and f̄ is at
    most the lowest raw value of the interval, zero rate, at once."""
    s = ConstraintSmoother(smoother_config(method="mpc", preview_horizon=0.5))
    for k in range(20):
        t = k * T
        s.set_force_preview(ForceLimitPreview(t, ("contact_normal",), [0.0], [[50.0]]))
        s.step_force(t)
    s.pop_events()
    t = 20 * T
    s.set_force_preview(ForceLimitPreview(t, ("contact_normal",), [0.0, 0.004], [[50.0], [10.0]]))
    out = s.step_force(t)
    ev = s.pop_events()
    assert any("start_violated" in e and "safe bound" in e for e in ev)
    assert out.values[0, 0] <= 10.0 and out.rates[0, 0] == 0.0


@pytest.mark.parametrize("form", ["banded", "sparse"])
def test_solver_failure_falls_back_and_never_feeds_the_failed_plan(monkeypatch, form):
    def fail(self, *a, **k):
        return linear_mpc.MpcSolution(False, "maximum iterations reached", None, None, 4000)

    def no_convergence(*a, **k):
        return banded_box_qp.BoxResult(False, None, None, 30)

    st, sv = np.array([0.0, 0.4]), np.array([[50.0], [20.0]])
    s = ConstraintSmoother(smoother_config(method="mpc", preview_horizon=0.5, force_form=form))
    run_force(s, ("contact_normal",), st, sv, 0.2)
    s.pop_events()
    if form == "banded":
        monkeypatch.setattr(banded_box_qp, "solve_box_qp", no_convergence)
        why = "did not converge"
    else:
        monkeypatch.setattr(linear_mpc.LinearMpc, "solve", fail)
        why = "maximum iterations reached"
    out = run_force(s, ("contact_normal",), st, sv, 0.6, t_start=0.2)
    ev = s.pop_events()
    assert any(why in e and "safe bound" in e for e in ev)
    assert all(o.rates[0, 0] == 0.0 for o in out)
    assert force_violations(st, sv[:, 0], out, 0.6) == 0


@pytest.mark.parametrize("form", ["per_axis", "sphere"])
def test_obstacle_jump_without_warning_gives_the_safe_bound(form):
    """An obstacle that jumps toward the robot 5 ms ahead, never previewed before: reported, and
    the output is at least as conservative as the raw obstacle over the whole interval."""
    sides = np.array([-1.0, -1.0, 1.0])
    s = ConstraintSmoother(smoother_config(method="mpc", preview_horizon=0.5, obstacle_formulation=form))
    c0, c1 = np.array([0.5, 0.4, 0.3]), np.array([0.5, 0.2, 0.3])
    for k in range(20):
        t = k * T
        times, vals = preview_of([0.0], c0[None, None], t, 0.5)
        s.set_obstacle_preview(ObstaclePreview(t, ("obstacle_1",), times, vals))
        s.step_obstacles(t)
    s.pop_events()
    t = 20 * T
    s.set_obstacle_preview(ObstaclePreview(t, ("obstacle_1",), [0.0, 0.005], np.array([[c0], [c1]])))
    out = s.step_obstacles(t)
    ev = s.pop_events()
    assert any("start_violated" in e and "safe bound" in e for e in ev)
    for tau in np.arange(0.0, T, DT):
        x = out.at(t + tau)[0][0]
        raw = c0 if tau < 0.005 else c1
        if form == "per_axis":
            assert np.all(sides * (x - raw) >= -1e-12)
        else:
            r = out.radius_at(t + tau, [0.05])[0][0]
            assert r >= 0.05 + np.linalg.norm(x - raw) - 1e-12


def test_obstacle_qp_failure_continues_the_previous_plan_then_stops_safely(monkeypatch):
    """The QP fails from t = 0.2 on: the last plan (which previews the jump at 0.45) is
    continued; the second jump (0.7 s) is not in it, so the continued plan stops passing the
    bound and the safe bound takes over; the output never violates the raw schedule."""
    st = np.array([0.0, 0.45, 0.7])
    sc = np.array([[[0.5, 0.4, 0.3]], [[0.5, 0.2, 0.3]], [[0.5, 0.1, 0.3]]])
    sides = np.array([-1.0, -1.0, 1.0])
    s = ConstraintSmoother(smoother_config(method="mpc", preview_horizon=0.3))
    run_obstacles(s, ("obstacle_1",), st, sc, 0.2)
    s.pop_events()
    monkeypatch.setattr(AxisQp, "solve", lambda self, *a, **kw: QpResult(False, "daqp exit flag -4", None, None, 0))
    out = run_obstacles(s, ("obstacle_1",), st, sc, 0.8, t_start=0.2)
    ev = s.pop_events()
    assert any("previous plan continued" in e for e in ev)
    assert any("safe bound" in e for e in ev)
    assert obstacle_violations(st, sc[:, 0], out, 0.8, sides=sides) == 0
