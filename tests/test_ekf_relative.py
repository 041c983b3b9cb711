"""The relative target (distance, heading error, elevation) and its first-order uncertainty."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from controllers.measurements import ImuSample
from huauv_stack.companion.ekf import EkfParams, RelativeEkf, relative_target
from huauv_stack.companion.ekf import _generated as gen
from huauv_stack.companion.ekf.synthetic import synthetic_flight


def _values(p, yaw, t):
    d = t - p
    e = math.atan2(d[1], d[0]) - yaw
    return np.array(
        [np.linalg.norm(d), math.atan2(math.sin(e), math.cos(e)), math.atan2(d[2], math.hypot(*d[:2]))]
    )


def test_values_and_wrap():
    p = np.array([0.0, 0.0, 2.5])
    t = np.array([3.6, -2.4, -1.0])
    r = relative_target(p, np.eye(3) * 1e-4, 0.0, 0.0, t)
    d = t - p
    assert r.distance_m == pytest.approx(np.linalg.norm(d))
    assert r.heading_error_rad == pytest.approx(math.atan2(-2.4, 3.6))
    assert r.elevation_rad == pytest.approx(math.atan2(-3.5, math.hypot(3.6, 2.4)))
    # bearing just under +pi, yaw just over -pi: the raw difference is ~2 pi, wrapped ~0
    r = relative_target([0, 0, 0], np.eye(3) * 1e-4, -3.1, 0.0, [-1.0, 0.01, 0.0])
    assert r.heading_error_rad == pytest.approx(math.atan2(0.01, -1.0) + 3.1 - 2 * math.pi)
    assert -math.pi <= r.heading_error_rad <= math.pi
    assert abs(r.heading_error_rad) < 0.06


def test_covariance_matches_monte_carlo():
    rng = np.random.default_rng(0)
    p = np.array([0.5, 0.2, 1.0])
    t = np.array([3.0, -1.5, -0.5])
    A = rng.standard_normal((3, 3)) * 0.04
    P = A @ A.T + np.eye(3) * 1e-4
    yaw, yaw_var = 0.4, 0.03**2
    r = relative_target(p, P, yaw, yaw_var, t)
    n = 40000
    ps = rng.multivariate_normal(p, P, n)
    ys = yaw + math.sqrt(yaw_var) * rng.standard_normal(n)
    vals = np.array([_values(pi, yi, t) for pi, yi in zip(ps, ys, strict=True)])
    mc = np.cov(vals.T)
    # first order vs sampled: agree to a few per cent at this spread (sampling error ~1 %)
    np.testing.assert_allclose(np.sqrt(np.diag(r.cov)), np.sqrt(np.diag(mc)), rtol=0.03)
    corr = r.cov / np.outer(r.sigma, r.sigma)
    corr_mc = mc / np.outer(np.sqrt(np.diag(mc)), np.sqrt(np.diag(mc)))
    np.testing.assert_allclose(corr, corr_mc, atol=0.03)


def test_yaw_variance_adds_to_heading_error_only():
    p, t, P = np.zeros(3), np.array([2.0, 1.0, 0.5]), np.eye(3) * 0.01
    r0 = relative_target(p, P, 0.2, 0.0, t)
    r1 = relative_target(p, P, 0.2, 0.1**2, t)
    assert r1.cov[1, 1] == pytest.approx(r0.cov[1, 1] + 0.1**2)
    assert r1.cov[0, 0] == pytest.approx(r0.cov[0, 0])
    assert r1.cov[2, 2] == pytest.approx(r0.cov[2, 2])


def test_degenerate_target_overhead():
    P = np.diag([0.01, 0.01, 0.04])
    r = relative_target([1.0, 1.0, 0.0], P, 0.0, 0.0, [1.0, 1.0, 2.0])
    assert r.distance_m == pytest.approx(2.0)
    assert r.heading_error_rad == 0.0
    assert r.elevation_rad == pytest.approx(math.pi / 2)
    assert r.cov[0, 0] == pytest.approx(0.04)
    assert r.cov[1, 1] == pytest.approx(math.pi**2 / 3)
    assert np.all(np.isfinite(r.cov))
    r = relative_target([1.0, 1.0, 0.0], P, 0.0, 0.0, [1.0, 1.0, 0.0])
    assert r.distance_m == 0.0 and np.all(np.isfinite(r.cov))


def test_relative_target_consistent_over_flights():
    """From the filter's estimate along 10 synthetic flights: (values - true values) normalised
    by the reported covariance averages chi-square(3) inside its 95 % bounds."""
    target = np.array([3.6, -2.4, -1.0])
    n_runs, d2 = 10, []
    for seed in range(n_runs):
        flight = synthetic_flight(100 + seed)
        ekf = RelativeEkf(EkfParams())
        per_run = []
        k = 0
        for m in flight.messages:
            ekf.process(m)
            if isinstance(m, ImuSample):
                k += 1
                if k % 100 == 0:
                    r = ekf.relative_target(target)
                    truth = flight.truth_at(m.t_s)
                    true_vals = _values(truth[:3], gen.yaw_of_quat(ekf.q)[0], target)
                    e = r.values - true_vals
                    e[1] = math.atan2(math.sin(e[1]), math.cos(e[1]))
                    if r.distance_m > 0.5:  # the arrival radius; angles blow up closer in
                        per_run.append(float(e @ np.linalg.solve(r.cov, e)))
        d2.append(np.mean(per_run))
    lo, hi = chi2.ppf([0.025, 0.975], 3 * n_runs) / n_runs
    avg = float(np.mean(d2))
    print(f"relative-target normalised error: {avg:.3f} in [{lo:.3f}, {hi:.3f}]")
    assert lo <= avg <= hi
