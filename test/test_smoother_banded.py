"""The banded box-QP solver (constraint_smoother/solvers/banded_box_qp.py) and its use in the obstacle
QP: exact optima checked by the KKT conditions (independently of any solver) and against DAQP on
the same problems, the DAQP fallback giving the same plan, and the obstacle MPC's plans equal with
either solver along a schedule with jumps."""

from __future__ import annotations

import daqp
import numpy as np
import pytest

from constraint_smoother.solvers import banded_box_qp as box
from constraint_smoother.solvers import obstacle_qp
from constraint_smoother.obstacle_mpc import ObstacleMpc
from constraint_smoother.solvers.obstacle_qp import AxisQp

T = 0.01


def random_band(rng, n: int, k: int) -> np.ndarray:
    """A random SPD matrix of bandwidth k (dense): L Lᵀ + 0.01 I with L lower-banded (no
    diagonal dominance, so not an M-matrix in general)."""
    L = np.diag(rng.uniform(0.5, 2.0, n))
    for d in range(1, min(k, n - 1) + 1):
        L += np.diag(rng.normal(size=n - d), -d)
    return L @ L.T + 0.01 * np.eye(n)


def kkt_residual(H, g, l, u, x) -> float:
    """Largest violation of the box QP's KKT conditions at x (feasibility; the gradient's sign
    on each bound; zero gradient where free), relative to the gradient's scale."""
    G = H @ x + g
    scale = 1.0 + np.abs(H).max() * (1.0 + np.abs(x).max())
    feas = max(float(np.max(l - x, initial=0.0)), float(np.max(x - u, initial=0.0)))
    at_l, at_u = np.isclose(x, l, rtol=0, atol=1e-12), np.isclose(x, u, rtol=0, atol=1e-12)
    free = ~(at_l | at_u)
    stat = np.abs(G[free]).max(initial=0.0)
    sign = max(float(np.max(-G[at_l & ~at_u], initial=0.0)), float(np.max(G[at_u & ~at_l], initial=0.0)))
    return max(feas, (stat + sign) / scale)


SOLVES = {"compiled": box.solve_box_qp, "reference": box.solve_box_qp_reference}


@pytest.fixture(params=sorted(SOLVES))
def solve_box(request):
    """Each path of the box QP: the compiled loop (numba) and the NumPy reference."""
    if request.param == "compiled" and not box.warm_up():
        pytest.skip("numba is not installed: the reference path only")
    return SOLVES[request.param]


@pytest.mark.parametrize("seed", range(30))
def test_box_qp_optimum_satisfies_kkt_and_equals_daqp(seed, solve_box):
    rng = np.random.default_rng(seed)
    n, k = int(rng.integers(1, 60)), int(rng.integers(1, 4))
    H = random_band(rng, n, k)
    g = rng.normal(size=n) * 5
    l = rng.normal(size=n) - 0.5
    u = l + np.abs(rng.normal(size=n))
    u[rng.random(n) < 0.15] = np.inf                    # some one-sided
    l[rng.random(n) < 0.15] = -np.inf
    fix = rng.random(n) < 0.1
    u[fix] = l[fix] = np.where(np.isfinite(l[fix]), l[fix], 0.0)   # some fixed (l = u)
    ab = box.band_of([np.diagonal(H, d).copy() if d < n else np.zeros(0) for d in range(k + 1)])
    res = solve_box(ab, g, l, u, max_iter=200)
    assert res.ok
    assert kkt_residual(H, g, l, u, res.x) < 1e-10
    big = 1e30
    x, _f, flag, _info = daqp.solve(H, g, np.zeros((0, n)), np.minimum(u, big), np.maximum(l, -big),
                                    np.zeros(n, dtype=np.intc))
    assert flag == 1
    np.testing.assert_allclose(res.x, x, atol=1e-8)
    # warm-started with its own partition it stops after one iteration
    again = solve_box(ab, g, l, u, res.partition)
    assert again.ok and again.iterations == 1
    np.testing.assert_array_equal(again.x, res.x)


@pytest.mark.parametrize("seed", range(60))
def test_the_compiled_loop_takes_the_reference_loops_steps(seed):
    """The same iterates as the NumPy loop, bit for bit: partition, iterations, x (the same
    banded Cholesky loop on the same numbers, the sums in the same order), from cold and warm
    starts, bandwidths 1, 2 and 3, the free set in runs and scattered, also when it does not
    converge in the iterations allowed."""
    if not box.warm_up():
        pytest.skip("numba is not installed")
    rng = np.random.default_rng(100 + seed)
    n, k = int(rng.integers(1, 120)), 1 + seed % 3
    H = random_band(rng, n, k)
    ab = box.band_of([np.diagonal(H, d).copy() if d < n else np.zeros(0) for d in range(k + 1)])
    g = rng.normal(size=n) * 10
    l = rng.normal(size=n) - 0.5
    u = l + np.abs(rng.normal(size=n))
    u[rng.random(n) < 0.15] = np.inf
    fix = rng.random(n) < 0.1
    u[fix] = l[fix]
    warm = None if seed % 2 else rng.integers(-1, 2, n).astype(np.int8)
    if warm is not None:
        warm[(warm == box.UPPER) & np.isinf(u)] = box.FREE      # a start at a finite bound
    max_iter = 2 if seed % 5 == 0 else 100
    ref = box.solve_box_qp_reference(ab, g, l, u, warm, max_iter=max_iter)
    got = box.solve_box_qp(ab, g, l, u, warm, max_iter=max_iter)
    assert (got.ok, got.iterations) == (ref.ok, ref.iterations)
    if ref.x is None:
        assert got.x is None and got.partition is None
    else:
        np.testing.assert_array_equal(got.x.view(np.uint64), ref.x.view(np.uint64))  # the bits
        np.testing.assert_array_equal(got.partition, ref.partition)


def test_signed_zeros_nan_bounds_and_read_only_inputs_on_both_paths(solve_box):
    """x = 0 on a bound at 0 comes back as np.clip gives it (its sign bit included); a NaN bound
    is no point on either path; read-only inputs (SmoothedObstacles' arrays are) give the same
    answer, and the compiled loop is not compiled again for them."""
    ab = np.array([[1.0]])
    ref = box.solve_box_qp_reference(ab, np.zeros(1), np.zeros(1), np.ones(1))
    res = solve_box(ab, np.zeros(1), np.zeros(1), np.ones(1))
    assert res.ok and res.x.view(np.uint64)[0] == ref.x.view(np.uint64)[0]
    nan = solve_box(ab, np.zeros(1), np.full(1, np.nan), np.ones(1))
    assert not nan.ok and nan.x is None
    H = random_band(np.random.default_rng(5), 20, 3)
    args = [box.band_of([np.diagonal(H, d).copy() for d in range(4)]), np.linspace(-3, 3, 20),
            np.full(20, -0.2), np.full(20, 0.2)]
    want = solve_box(*args)
    for a in args:
        a.setflags(write=False)
    got = solve_box(*args)
    assert got.ok and np.array_equal(got.x, want.x)
    kernel = box._compiled()
    if kernel is not None and solve_box is box.solve_box_qp:
        assert len(kernel.solve.signatures) == 1


def test_a_compiled_loop_that_fails_to_load_leaves_the_numpy_loop(monkeypatch):
    """A broken numba (here: the warm-up solve raising) warns and falls back, not a crash."""
    import constraint_smoother.solvers as solvers

    class Broken:
        @staticmethod
        def solve(*args):
            raise RuntimeError("no LLVM here")

    monkeypatch.setattr(solvers, "compiled_box_qp", Broken, raising=False)
    monkeypatch.setattr(box, "_KERNEL", [])
    with pytest.warns(RuntimeWarning, match="NumPy loop solves instead"):
        assert not box.warm_up()
    H = np.diag([2.0, 3.0])
    res = box.solve_box_qp(box.band_of([np.diagonal(H, d).copy() for d in range(2)]),
                           np.array([-2.0, 3.0]), np.zeros(2), np.full(2, 5.0))
    assert res.ok and np.allclose(res.x, [1.0, 0.0])


def test_a_matrix_not_positive_definite_fails_on_both_paths(solve_box):
    """H with a negative pivot on the free set: no point, on either path (a pivot ≤ 0)."""
    H = np.diag([1.0, -1.0, 2.0, 3.0])
    ab = box.band_of([np.diagonal(H, d).copy() for d in range(2)])
    res = solve_box(ab, np.ones(4), np.full(4, -5.0), np.full(4, 5.0))
    assert not res.ok and res.x is None


def test_band_helpers_match_the_dense_matrix():
    rng = np.random.default_rng(0)
    H = random_band(rng, 12, 3)
    ab = box.band_of([np.diagonal(H, d).copy() for d in range(4)])
    x = rng.normal(size=12)
    np.testing.assert_allclose(box.band_matvec(ab, x), H @ x)
    idx = np.array([0, 2, 3, 7, 8, 11])
    sub = box.sub_band(ab, idx)
    dense = np.zeros((idx.size, idx.size))
    for d in range(4):
        dense += np.diag(sub[3 - d, d:], d) + (np.diag(sub[3 - d, d:], -d) if d else 0)
    np.testing.assert_allclose(dense, H[np.ix_(idx, idx)])
    run = np.arange(3, 9)                         # a run of variables: the band's own columns
    sub = box.sub_band(ab, run)
    for d in range(4):
        np.testing.assert_array_equal(sub[3 - d, d:], np.diagonal(H[np.ix_(run, run)], d))
    np.testing.assert_array_equal(box.dense_of(ab), H)


def test_a_failure_to_converge_is_reported_not_returned(solve_box):
    """Too few iterations for a cold start with many active bounds: ok False, no point."""
    rng = np.random.default_rng(3)
    H = random_band(rng, 40, 3)
    g = rng.normal(size=40) * 50
    res = solve_box(box.band_of([np.diagonal(H, d).copy() for d in range(4)]), g,
                           np.full(40, -0.1), np.full(40, 0.1), max_iter=1)
    assert not res.ok and res.x is None


def _jump_schedule():
    c0 = np.array([0.56, 0.40, 0.27])
    return np.array([0.0, 1.003, 2.507]), np.array([c0, c0 - [0.0, 0.35, 0.0], c0])


def _preview(tabs, cents, t, horizon):
    k = max(np.searchsorted(tabs, t, side="right") - 1, 0)
    keep = (np.arange(len(tabs)) >= k) & (tabs <= t + horizon + 1e-9)
    tt = tabs[keep].copy()
    tt[0] = t
    return tt, cents[keep]


@pytest.mark.parametrize("dynamic", [False, True])
def test_obstacle_mpc_plans_equal_with_banded_and_daqp(dynamic):
    """Jumps toward and away from the robot entering the preview: the banded solver's plans
    (with its DAQP fallbacks) equal DAQP's, step after step, and it fell back on few steps."""
    N = 100
    mpcs = {s: ObstacleMpc(0.05, N, T, 1e5, 1.0, (-1, -1, 1), dynamic=dynamic, solver=s)
            for s in ("banded", "daqp")}
    tabs, cents = _jump_schedule()
    steps = 0
    for k in range(0, 320):
        t = round(k * T, 9)
        tt, cc = _preview(tabs, cents, t, N * T)
        out = {s: m.step(tt, cc, t) for s, m in mpcs.items()}
        assert out["banded"].report.status in ("solved", "initialised")
        np.testing.assert_allclose(out["banded"].positions[:2], out["daqp"].positions[:2], atol=1e-7)
        np.testing.assert_allclose(out["banded"].positions, out["daqp"].positions, atol=1e-4)
        steps += 1
    fallbacks = sum(ax.fallbacks for ax in mpcs["banded"]._axes)
    assert fallbacks < 0.2 * 3 * steps


def test_the_daqp_fallback_gives_the_same_plan(monkeypatch):
    """The banded path forced onto its fallback (no iteration allowed) still returns the optimum."""
    N, side = 80, -1.0
    rho = 1e-5 / T**6
    P0 = np.full(3, 0.4)
    xm = np.where(np.arange(N) < 50, 0.4, 0.2)
    b = side * np.where(np.arange(N) < 47, 0.4, 0.2)
    cap = np.full(N, -0.2)
    ref = AxisQp(N, rho, side, "daqp").solve(P0, xm, np.ones(N), b, cap)
    fast = AxisQp(N, rho, side, "banded")
    r1 = fast.solve(P0, xm, np.ones(N), b, cap)
    monkeypatch.setattr(obstacle_qp, "BANDED_ITER", 0)
    slow = AxisQp(N, rho, side, "banded")
    r2 = slow.solve(P0, xm, np.ones(N), b, cap)
    assert ref.ok and r1.ok and r2.ok and slow.fallbacks == 1 and fast.fallbacks == 0
    np.testing.assert_allclose(r1.x, ref.x, atol=1e-7)
    np.testing.assert_allclose(r2.x, ref.x, atol=1e-7)
    assert np.all(side * r1.x >= b) and np.all(side * r1.x <= cap)


def test_the_fallback_reuses_its_daqp_model_with_the_answers_of_a_cold_solve(monkeypatch):
    """Every step on the fallback (no banded iteration allowed), the reference moving and a
    variable fixed (l = u) on some steps: each plan is the cold ``daqp.solve`` of the same
    reduced problem (to rounding), with the same iterations, and DAQP's set-up (the dense
    factorisation) ran once per set of fixed variables, not once per step."""
    monkeypatch.setattr(obstacle_qp, "BANDED_ITER", 0)
    N, side, rho = 60, -1.0, 1e-5 / T**6
    qp = AxisQp(N, rho, side, "banded")
    setups = []
    real_model = daqp.Model

    class CountingModel(real_model):
        def setup(self, *args, **kwargs):
            setups.append(args[0].shape[0])
            return super().setup(*args, **kwargs)

    monkeypatch.setattr(obstacle_qp.daqp, "Model", CountingModel)
    cold = []
    real_solve = daqp.solve
    P0, w = np.full(3, 0.4), np.ones(N)
    for k in range(12):
        xm = np.where(np.arange(N) < 40 - k, 0.4, 0.2)
        b = side * np.where(np.arange(N) < 37 - k, 0.4, 0.2)
        cap = np.full(N, -0.1)                           # p ≥ 0.1: not binding with b
        if k % 3 == 2:
            cap[N - 1] = b[N - 1]                        # the last point fixed: another model
        g1, g2 = qp.model.gradient(P0, xm, w)
        warm = None if qp._last is None else obstacle_qp._shift(qp._last, [N]).astype(np.int8)
        res = qp.solve(P0, xm, w, b, cap)
        # the same reduced problem, cold (lo, hi of s·p turned into bounds on p: side < 0)
        l, u = -cap, -b
        fixed = l == u
        keep = np.flatnonzero(~fixed)
        H = qp.model.hessian(w)
        g = (g1 + g2)[keep] + H[np.ix_(keep, np.flatnonzero(fixed))] @ l[fixed]
        sense = np.zeros(keep.size, np.intc)
        if warm is not None:
            sense[warm[keep] == box.LOWER] = 3
            sense[warm[keep] == box.UPPER] = 1
        x, _f, flag, info = real_solve(H[np.ix_(keep, keep)], g, np.zeros((0, keep.size)),
                                       np.minimum(u[keep], 1e30), np.maximum(l[keep], -1e30), sense)
        cold.append(info["iterations"])
        assert res.ok and flag == 1 and res.iterations == info["iterations"]
        np.testing.assert_allclose(res.x[keep], np.clip(x, l[keep], u[keep]), rtol=0, atol=1e-10)
        np.testing.assert_array_equal(res.x[fixed], l[fixed])
    assert qp.fallbacks == 12 and setups == [N, N - 1]
    assert max(cold) > 0          # warm starts that still had work to do


def test_a_smoother_loads_the_compiled_loop_when_it_is_built(monkeypatch):
    """The compiled loop is imported (and compiled or loaded from numba's cache: seconds in a
    fresh clone) when a smoother with a banded form is built, so a node pays it at start-up and
    not in its first MPC step; not for a smoother without a banded form."""
    from constraint_smoother.config import SmootherConfig
    from constraint_smoother.smoother import ConstraintSmoother
    monkeypatch.setattr(box, "_KERNEL", [])
    ConstraintSmoother(SmootherConfig(force_form="sparse", obstacle_solver="daqp"))
    assert box._KERNEL == []
    ConstraintSmoother(SmootherConfig())
    assert len(box._KERNEL) == 1
