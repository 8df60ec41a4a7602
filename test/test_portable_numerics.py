"""The numbers of a run do not depend on the CPU's BLAS kernel, NumPy's instruction-set dispatch or
numba's target CPU (README, "Same numbers on every machine").

The golden bags' runs (test/golden/: E1's force step, E2's jump, recorded over ROS) made again in
one process (the loop that equals the ROS run bit for bit, test_system_equality.py) under each
OpenBLAS kernel this CPU can run (``OPENBLAS_CORETYPE``: Prescott, Sandybridge, Haswell, Zen,
SkylakeX, and unset), with NumPy's dispatch narrowed to x86-64-v2 (``NPY_DISABLE_CPU_FEATURES``)
and with numba compiling for a generic x86-64 (``NUMBA_CPU_NAME=generic``): every torque equal to
the golden bag's command bit for bit, and every smoothed bound equal across the runs. Before the
banded Cholesky of :mod:`constraint_smoother.solvers.banded_cholesky` and the products of
:mod:`smooth_constraint_control.qp_support.fixed_order`, the Haswell kernel moved E2's smoothed
sphere by 3.7e-8 m and its torques by 2.5e-6 N m on this machine.

The pieces on their own: the banded Cholesky against a dense solve and LAPACK, the products
against NumPy's."""

from __future__ import annotations

import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from constraint_smoother.solvers import banded_box_qp as box
from constraint_smoother.solvers.banded_cholesky import solve_in_place
from smooth_constraint_control.contract import topics as contract
from smooth_constraint_control.qp_support import fixed_order as fo
from smooth_constraint_control.recording import readers
from smooth_constraint_control.system.run_config import scenario_for_run
from system_support import GOLDEN, NS, commands_by_stamp, golden_manifest
from test_smoother_banded import random_band

WORKER = Path(__file__).resolve().parent / "portable_run.py"


def _cpu_flags() -> set[str]:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def _variants(tmp_path) -> dict[str, dict]:
    """{name: environment changes} of the runs: the BLAS kernels this CPU has the instructions
    for, NumPy narrowed to its baseline, numba's generic CPU (with its own cache)."""
    flags = _cpu_flags()
    kernels = {"Prescott": "sse3" in flags or "pni" in flags, "Sandybridge": "avx" in flags,
               "Haswell": {"avx2", "fma"} <= flags, "Zen": {"avx2", "fma"} <= flags,
               "SkylakeX": "avx512f" in flags}
    out = {"unset": {}}
    out.update({k: {"OPENBLAS_CORETYPE": k} for k, ok in kernels.items() if ok})
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    above_v2 = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    if above_v2:
        out["numpy_x86_64_v2"] = {"NPY_DISABLE_CPU_FEATURES": " ".join(above_v2)}
    out["numba_generic"] = {"NUMBA_CPU_NAME": "generic",
                            "NUMBA_CACHE_DIR": str(tmp_path / "numba_generic_cache")}
    return out


def _run(name: str, changes: dict, tmp_path: Path) -> dict[str, np.ndarray]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("OPENBLAS_")}
    env.update(changes)
    out = tmp_path / f"{name}.npz"
    proc = subprocess.run([sys.executable, str(WORKER), str(out)], env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, f"{name}: {proc.stderr[-2000:]}"
    with np.load(out) as f:
        return dict(f)


def _golden_torques(name: str) -> np.ndarray:
    spec = golden_manifest()[name]
    scenario = scenario_for_run(spec["scenario"], spec["duration"])
    cmds = commands_by_stamp(readers.read_mcap(GOLDEN / name)[contract.EFFORT_COMMANDS])
    return np.array([cmds[k * scenario.dt_ns][0] for k in range(scenario.n_steps)])


def test_the_golden_runs_are_bit_identical_under_every_kernel_and_dispatch(tmp_path):
    variants = _variants(tmp_path)
    assert {"unset", "Prescott", "numba_generic"} <= set(variants)
    with ThreadPoolExecutor(max_workers=2) as pool:
        runs = dict(zip(variants, pool.map(lambda kv: _run(*kv, tmp_path), variants.items())))
    base = runs["unset"]
    for name in golden_manifest():
        want = _golden_torques(name)
        got = base[f"{name}/tau"]
        assert got.shape == want.shape
        # the in-process loop gives the bag's commands, bit for bit (as over ROS)
        assert np.array_equal(got.view(np.uint64), want.view(np.uint64)), \
            f"{name}: max |dtau| {np.abs(got - want).max():.3e} N m vs the golden bag"
        assert np.ptp(got, axis=0).max() > 1.0         # the torques move: not a trivial equality
    for variant, arrays in runs.items():
        assert arrays.keys() == base.keys()
        for key, a in arrays.items():
            b = base[key]
            same = a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
            assert same, (f"{variant}: {key} differs from the run with the default environment "
                          f"(max |diff| {np.nanmax(np.abs(a - b)) if a.shape == b.shape else 'shape'})")


@pytest.mark.parametrize("seed", range(20))
def test_banded_cholesky_solves_like_a_dense_solve_and_lapack(seed):
    rng = np.random.default_rng(seed)
    n, k = int(rng.integers(1, 160)), int(rng.integers(1, 5))
    H = random_band(rng, n, k)
    ab = box.band_of([np.diagonal(H, d).copy() if d < n else np.zeros(0) for d in range(k + 1)])
    b = rng.normal(size=n)
    x = b.copy()
    assert solve_in_place(ab.copy(), n, x)
    scale = np.linalg.cond(H) * np.finfo(float).eps
    np.testing.assert_allclose(x, np.linalg.solve(H, b), rtol=0, atol=100 * scale * np.abs(x).max())
    np.testing.assert_allclose(x, sla.solveh_banded(ab, b), rtol=0, atol=100 * scale * np.abs(x).max())
    np.testing.assert_allclose(H @ x, b, rtol=0, atol=1e-9 * (1 + np.abs(b).max()))


def test_banded_cholesky_refuses_what_is_not_positive_definite():
    for H in (np.diag([1.0, -1.0, 2.0]), np.diag([1.0, 0.0, 2.0]), np.diag([1.0, np.nan, 2.0]),
              np.array([[1.0, 2.0], [2.0, 1.0]])):
        ab = box.band_of([np.diagonal(H, d).copy() for d in range(2)])
        assert not solve_in_place(ab, H.shape[0], np.ones(H.shape[0]))


def test_banded_cholesky_compiled_equals_python_bit_for_bit():
    """The kernel numba compiles (compiled_box_qp) and the plain function give the same bits."""
    if not box.warm_up():
        pytest.skip("numba is not installed")
    from constraint_smoother.solvers.compiled_box_qp import _cholesky
    rng = np.random.default_rng(7)
    for _ in range(20):
        n, k = int(rng.integers(1, 150)), int(rng.integers(1, 4))
        H = random_band(rng, n, k)
        ab = box.band_of([np.diagonal(H, d).copy() if d < n else np.zeros(0) for d in range(k + 1)])
        b = rng.normal(size=n)
        x1, x2 = b.copy(), b.copy()
        assert _cholesky(ab.copy(), n, x1) and solve_in_place(ab.copy(), n, x2)
        assert np.array_equal(x1.view(np.uint64), x2.view(np.uint64))


def test_fixed_order_products_equal_numpys_to_rounding():
    rng = np.random.default_rng(3)
    for sa, sb in (((6, 7), (7, 6)), ((150, 3), (3,)), ((3,), (3, 4)), ((5,), (5,)), ((3, 3), (3, 3))):
        a, b = rng.normal(size=sa), rng.normal(size=sb)
        np.testing.assert_allclose(fo.matmul(a, b), a @ b, rtol=1e-13, atol=1e-13)
    out = np.empty((6, 6))
    a, b = rng.normal(size=(6, 7)), rng.normal(size=(7, 6))
    assert fo.matmul(a, b, out=out) is out
    np.testing.assert_allclose(out, a @ b, rtol=1e-13, atol=1e-13)
    v = rng.normal(size=3)
    assert fo.dot(v, v) == pytest.approx(float(v @ v), rel=1e-15)
    assert fo.norm(v) == pytest.approx(float(np.linalg.norm(v)), rel=1e-15)
    with pytest.raises(ValueError, match="1-D or 2-D"):
        fo.matmul(np.zeros((2, 2, 2)), np.zeros(2))

