"""Run metrics of DESIGN.md, from time series (ROS-free; the bag readers and the in-process loop
both feed it, so the table is the same however a run was made).

All metrics are taken over the metrics window t ≥ ``t_start`` (1 s by default, DESIGN.md):

- max |τ| [N m] over all joints, and per joint; the same of τ − g(q), the torque beyond the
  gravity load of the recorded pose (what moves, stops and pushes the arm);
- max |τ̇| [N m/s]: τ̇ is the first difference of the *commanded* torque divided by dt
  (τ̇_k = (τ_k − τ_{k−1}) / dt), overall and per joint; a difference counts when its later sample
  is in the window;
- min signed distance robot – real obstacle [m] (must stay ≥ 0);
- max measured contact force above the original (raw) f_max [N] (≤ 0 means never above);
- RMS task tracking error [m];
- how far the smoothed bound stays from the raw one (mean and max over the window): for an
  obstacle ‖c̄ − c‖ + (r̄ − r) [m] (centre offset plus radius growth; the per-axis formulation
  keeps r̄ = r), for a force limit f_max − f̄ [N];
- count of QP infeasibilities / slack use;
- solve-time statistics (median, p99) [s].
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from constraint_smoother.conservativeness import TOL as CONSERVATIVE_TOL


@dataclass(frozen=True)
class TimingStats:
    median: float
    p99: float
    max: float
    count: int

    @staticmethod
    def of(samples) -> "TimingStats":
        s = np.asarray(samples, dtype=float)
        s = s[np.isfinite(s)]
        if s.size == 0:
            return TimingStats(float("nan"), float("nan"), float("nan"), 0)
        return TimingStats(float(np.median(s)), float(np.percentile(s, 99)), float(s.max()), int(s.size))


def _window(t: np.ndarray, t_start: float) -> np.ndarray:
    return np.asarray(t, dtype=float) >= t_start - 1e-12


def torque_metrics(t, tau, dt: float, t_start: float = 1.0) -> dict:
    """max |τ| and max |τ̇| (first difference of the commanded torque / dt), overall and per joint."""
    t = np.asarray(t, dtype=float)
    tau = np.asarray(tau, dtype=float)
    if tau.ndim != 2 or tau.shape[0] != t.shape[0]:
        raise ValueError(f"tau must be (K, n) with K = len(t); got {tau.shape} for {t.shape}")
    w = _window(t, t_start)
    if not w.any():
        raise ValueError(f"no sample at or after t_start = {t_start} s")
    tau_w = tau[w]
    rate = np.diff(tau, axis=0) / dt
    rate_w = rate[w[1:]]
    per_joint_tau = np.abs(tau_w).max(axis=0)
    per_joint_rate = np.abs(rate_w).max(axis=0) if rate_w.size else np.zeros(tau.shape[1])
    return {
        "max_abs_tau": float(per_joint_tau.max()),
        "max_abs_tau_per_joint": per_joint_tau.tolist(),
        "max_abs_tau_dot": float(per_joint_rate.max()),
        "max_abs_tau_dot_per_joint": per_joint_rate.tolist(),
    }


def bound_gap(t, gap, t_start: float = 1.0) -> dict:
    """{"mean", "max"} of a (K,) or (K, m) gap series over the window (the max over its columns
    at each instant; NaN samples, where no smoothed bound was held yet, are left out)."""
    g = np.asarray(gap, dtype=float)
    if g.ndim == 2:
        g = np.max(g, axis=1) if g.shape[1] else np.full(g.shape[0], np.nan)
    g = g[_window(t, t_start)]
    g = g[np.isfinite(g)]
    if not g.size:
        return {"mean": None, "max": None}
    return {"mean": float(g.mean()), "max": float(g.max())}


def obstacle_gap(real, smoothed, radii_raw, radii_smoothed) -> np.ndarray:
    """(K, no) ‖c̄ − c‖ + (r̄ − r): how much farther the smoothed sphere reaches than the real one
    at each instant (its centre offset plus its radius growth) [m]."""
    real = np.asarray(real, float)
    off = np.linalg.norm(np.asarray(smoothed, float) - real, axis=-1)
    return off + (np.asarray(radii_smoothed, float) - np.asarray(radii_raw, float)[None, :])


def less_conservative_steps(real, smoothed, radii_raw, radii_smoothed, smoother: dict) -> int:
    """Steps at which a smoothed obstacle was less conservative than the real one, by the
    definitions of ``constraint_smoother.conservativeness`` (there on the published outputs at
    every 1 ms instant; here on a run's per-step series, as the controller evaluated them):
    per_axis, s_i (x̄_i − c_i) < −TOL on some axis (s the smoother's ``obstacle_sides``, 3 or 3 per
    obstacle); sphere, r̄ < r + ‖x̄ − c‖ − TOL."""
    real, smoothed = np.asarray(real, float), np.asarray(smoothed, float)   # (K, no, 3)
    if not real.size:
        return 0
    if smoother.get("obstacle_formulation", "per_axis") == "sphere":
        reach = np.asarray(radii_raw, float)[None, :] + np.linalg.norm(smoothed - real, axis=-1)
        bad = np.asarray(radii_smoothed, float) < reach - CONSERVATIVE_TOL
    else:
        sides = np.reshape(np.asarray(smoother["obstacle_sides"], float), (-1, 3))
        bad = np.any(sides[None, :, :] * (smoothed - real) < -CONSERVATIVE_TOL, axis=-1)
    return int(np.count_nonzero(np.any(bad, axis=-1)))


def min_over_window(t, values, t_start: float = 1.0) -> float:
    """Minimum of a series over the window (e.g. the signed distance to the real obstacle)."""
    v = np.asarray(values, dtype=float)[_window(t, t_start)]
    return float(v.min()) if v.size else float("nan")


def max_excess(t, measured, limit, t_start: float = 1.0) -> float:
    """max(measured − limit) over the window (the contact force above the original f_max)."""
    w = _window(t, t_start)
    d = np.asarray(measured, dtype=float)[w] - np.asarray(limit, dtype=float)[w]
    return float(d.max()) if d.size else float("nan")


def rms(t, errors, t_start: float = 1.0) -> float:
    """RMS of the error norm over the window; ``errors`` is (K,) or (K, m)."""
    e = np.asarray(errors, dtype=float)[_window(t, t_start)]
    if e.ndim == 2:
        e = np.linalg.norm(e, axis=1)
    return float(np.sqrt(np.mean(e**2))) if e.size else float("nan")


@dataclass(frozen=True)
class RunMetrics:
    """The per-run row of the results table."""

    max_abs_tau: float
    max_abs_tau_dot: float
    max_abs_tau_per_joint: list
    max_abs_tau_dot_per_joint: list
    min_obstacle_distance: float | None
    max_force_above_fmax: float | None
    rms_tracking_error: float | None
    qp_failures: int
    slack_uses: int
    controller_solve: TimingStats | None
    smoother_solve: TimingStats | None

    def to_dict(self) -> dict:
        return asdict(self)
