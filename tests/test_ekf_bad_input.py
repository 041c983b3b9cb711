"""Bad input: NaN measurements, out-of-order timestamps and 50-sigma outliers are rejected and
counted, the estimate never becomes NaN, and the covariance stays symmetric positive definite
(a hypothesis property test over arbitrary sequences of predictions and updates)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.measurements import (
    AttitudeSample,
    BaroReading,
    DepthReading,
    ImuSample,
    PositionFix,
    UsblFix,
)
from huauv_stack.companion.ekf import EkfParams, RelativeEkf, predict, update
from huauv_stack.companion.ekf import _generated as gen
from huauv_stack.companion.ekf.synthetic import run_filter, synthetic_flight

NAN = float("nan")


def _spd(P) -> bool:
    if not np.array_equal(P, P.T):
        return False
    try:
        np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        return False
    return True


def _ekf(z=1.5, t=1.0) -> RelativeEkf:
    ekf = RelativeEkf(EkfParams())
    P0 = np.diag([0.02**2] * 3 + [0.05**2] * 3 + [0.1**2] * 3)
    ekf.initialize(np.r_[0.0, 0.0, z, np.zeros(6)], P0, t)
    ekf.set_attitude(AttitudeSample(t, np.array([1.0, 0.0, 0.0, 0.0])))
    ekf.last_imu_t_s = t
    return ekf


def _snapshot(ekf):
    return ekf.x.copy(), ekf.P.copy(), ekf.t_s


def _unchanged(ekf, snap) -> bool:
    return np.array_equal(ekf.x, snap[0]) and np.array_equal(ekf.P, snap[1]) and ekf.t_s == snap[2]


BAD_NAN = [
    ImuSample(1.01, np.zeros(3), np.array([0.0, NAN, 9.81])),
    ImuSample(NAN, np.zeros(3), np.array([0.0, 0.0, 9.81])),
    AttitudeSample(1.01, np.array([1.0, NAN, 0.0, 0.0])),
    PositionFix(1.01, np.array([0.0, NAN, 1.5]), np.full(3, 0.02), "tank"),
    PositionFix(1.01, np.array([0.0, 0.0, 1.5]), np.array([0.02, NAN, 0.02]), "tank"),
    PositionFix(1.01, np.array([0.0, 0.0, math.inf]), np.full(3, 0.02), "tank"),
    PositionFix(1.01, np.array([0.0, 0.0, 1.5]), np.array([0.02, 0.0, 0.02]), "tank"),
    UsblFix(1.01, np.array([NAN, 0.0, -1.0]), np.full(3, 0.05)),
    DepthReading(1.01, NAN, 0.005),
    DepthReading(1.01, 0.5, NAN),
    BaroReading(1.01, NAN, 0.1),
    BaroReading(NAN, 1.5, 0.1),
]


@pytest.mark.parametrize("msg", BAD_NAN, ids=lambda m: type(m).__name__)
def test_nan_rejected_and_counted(msg):
    ekf = _ekf()
    snap = _snapshot(ekf)
    assert ekf.process(msg) is False
    assert ekf.rejected["nan"] == 1
    assert sum(ekf.rejected.values()) == 1
    assert _unchanged(ekf, snap)
    assert np.all(np.isfinite(ekf.x))


def test_out_of_order_rejected_and_counted():
    ekf = _ekf(t=1.0)
    assert ekf.process(ImuSample(1.01, np.zeros(3), np.array([0.0, 0.0, 9.81])))
    assert ekf.process(PositionFix(1.01, np.array([0.0, 0.0, 1.5]), np.full(3, 0.02), "tank"))
    snap = _snapshot(ekf)
    stale = [
        ImuSample(1.01, np.zeros(3), np.array([0.0, 0.0, 9.81])),  # not newer than the last
        ImuSample(1.005, np.zeros(3), np.array([0.0, 0.0, 9.81])),
        PositionFix(1.0, np.array([0.0, 0.0, 1.5]), np.full(3, 0.02), "tank"),
        UsblFix(0.5, np.array([0.0, 0.0, -1.0]), np.full(3, 0.05)),
        DepthReading(1.009, 0.5, 0.005),
        BaroReading(0.9, 1.5, 0.1),
    ]
    for m in stale:
        assert ekf.process(m) is False
    assert ekf.rejected["out_of_order"] == len(stale)
    assert _unchanged(ekf, snap)
    # the attitude is checked against its own stream
    assert ekf.process(AttitudeSample(1.02, np.array([1.0, 0.0, 0.0, 0.0])))
    assert not ekf.process(AttitudeSample(1.015, np.array([1.0, 0.0, 0.0, 0.0])))
    assert ekf.rejected_by[("attitude", "out_of_order")] == 1


def test_invalid_quaternion_rejected():
    ekf = _ekf()
    assert not ekf.process(AttitudeSample(1.01, np.array([2.0, 0.0, 0.0, 0.0])))
    assert ekf.rejected["invalid"] == 1


@pytest.mark.parametrize(
    "make,dof",
    [
        (lambda: PositionFix(1.0, np.array([0.0, 50 * 0.02, 1.5]), np.full(3, 0.02), "tank"), 3),
        (lambda: BaroReading(1.0, 1.5 + 50 * 0.1, 0.1), 1),
    ],
)
def test_50_sigma_outlier_rejected_and_exposed(make, dof):
    ekf = _ekf()
    snap = _snapshot(ekf)
    msg = make()
    assert ekf.process(msg) is False
    assert ekf.rejected["outlier"] == 1
    assert _unchanged(ekf, snap)
    src = "position" if dof == 3 else "baro"
    inn = ekf.innovations[src]
    assert not inn.accepted and inn.reason == "outlier"
    assert inn.y.shape == (dof,) and inn.S.shape == (dof, dof)
    # 50 measurement sigmas off, seen through S = P_prior + R (prior sigma 0.02 m here)
    r_sigma = 0.02 if dof == 3 else 0.1
    expected = 50 * r_sigma / math.sqrt(r_sigma**2 + 0.02**2)
    assert inn.mahalanobis == pytest.approx(expected, rel=1e-9)
    assert inn.d2 == pytest.approx(float(inn.y @ np.linalg.solve(inn.S, inn.y)))
    assert inn.d2 > inn.gate_d2


def test_accepted_update_exposes_filterpy_fields():
    ekf = _ekf()
    z = np.array([0.01, -0.01, 1.52])
    assert ekf.process(PositionFix(1.0, z, np.full(3, 0.02), "tank"))
    S = ekf.P_prior[:3, :3] + np.eye(3) * 0.02**2
    np.testing.assert_allclose(ekf.S, S, rtol=1e-12)
    np.testing.assert_allclose(ekf.y, z - np.array([0.0, 0.0, 1.5]))
    np.testing.assert_allclose(ekf.SI @ ekf.S, np.eye(3), atol=1e-9)
    assert ekf.mahalanobis == pytest.approx(math.sqrt(ekf.y @ np.linalg.solve(S, ekf.y)))
    assert math.isfinite(ekf.log_likelihood)


def test_gate_reset_after_many_consecutive_rejections():
    """If the estimate, not the source, is wrong (here: started 2 m off), the gate opens after
    gate_reset_count consecutive rejections and the filter follows the source."""
    ekf = _ekf(z=3.5)
    ekf.P = np.diag([1e-4] * 3 + [1e-4] * 3 + [1e-4] * 3)
    n = ekf.params.gate_reset_count
    for i in range(n):
        ekf.process(PositionFix(1.0 + 0.1 * i, np.array([0.0, 0.0, 1.5]), np.full(3, 0.02), "tank"))
    assert ekf.events["gate_reset"] == 1
    assert ekf.rejected["outlier"] == n - 1
    assert abs(ekf.x[2] - 1.5) < 0.1


def test_flight_with_injected_faults():
    """A synthetic flight with NaNs, stale repeats and 50-sigma outliers injected: each one is
    refused and counted, the estimate stays finite with an SPD covariance, and it ends as good
    as the clean flight."""
    flight = synthetic_flight(4)
    clean = run_filter(flight, RelativeEkf())
    rng = np.random.default_rng(0)
    msgs, injected = [], {"nan": [], "out_of_order": [], "outlier": []}
    last_fix = None
    for i, m in enumerate(flight.messages):
        kind = None
        if isinstance(m, PositionFix | UsblFix | DepthReading | BaroReading) and i % 7 == 0:
            kind = ("nan", "out_of_order", "outlier")[int(rng.integers(3))]
        if kind == "nan":  # replaces the message
            msgs.append((_with_nan(m), kind))
        elif kind == "outlier":  # replaces the message
            msgs.append((_outlier(m), kind))
        else:
            msgs.append((m, None))
            if kind == "out_of_order" and last_fix is not None:  # a repeat, after it
                msgs.append((last_fix, kind))
        if isinstance(m, PositionFix | UsblFix):
            last_fix = m
    ekf = RelativeEkf()
    errors = []
    for m, kind in msgs:
        used = ekf.process(m)
        if kind is not None:
            assert used is False, (kind, m)
            injected[kind].append(m)
        assert np.all(np.isfinite(ekf.x))
        if isinstance(m, ImuSample):
            errors.append(np.linalg.norm(ekf.x[:3] - flight.truth_at(m.t_s)[:3]))
    assert ekf.rejected["nan"] == len(injected["nan"]) > 10
    assert ekf.rejected["out_of_order"] == len(injected["out_of_order"]) > 10
    assert ekf.rejected["outlier"] >= len(injected["outlier"]) > 10
    assert _spd(ekf.P)
    rmse = float(np.sqrt(np.mean(np.square(errors[1:]))))
    rmse_clean = float(np.sqrt(np.mean(np.sum(clean.error[:, :3] ** 2, 1))))
    print(f"RMSE with faults {rmse:.4f} m, clean {rmse_clean:.4f} m")
    assert rmse < 1.2 * rmse_clean


def _with_nan(m):
    if isinstance(m, PositionFix | UsblFix):
        p = m.position_m.copy()
        p[1] = NAN
        return dataclasses.replace(m, position_m=p)
    if isinstance(m, DepthReading):
        return dataclasses.replace(m, depth_m=NAN)
    return dataclasses.replace(m, altitude_m=NAN)


def _outlier(m):
    if isinstance(m, PositionFix | UsblFix):
        return dataclasses.replace(m, position_m=m.position_m + 50 * m.sigma_m * np.array([1, 0, 0]))
    if isinstance(m, DepthReading):
        return dataclasses.replace(m, depth_m=m.depth_m + 50 * m.sigma_m)
    return dataclasses.replace(m, altitude_m=m.altitude_m + 50 * m.sigma_m)


# ----------------------------------------------------------------------------- property tests

finite = st.floats(allow_nan=False, allow_infinity=False)
vec3 = st.lists(st.floats(-100, 100), min_size=3, max_size=3).map(np.array)
quat = (
    st.lists(st.floats(-1, 1), min_size=4, max_size=4)
    .map(np.array)
    .filter(lambda q: np.linalg.norm(q) > 0.1)
    .map(lambda q: q / np.linalg.norm(q))
)
sigma = st.floats(1e-3, 1e2)
op = st.one_of(
    st.tuples(st.just("imu"), st.floats(1e-4, 1.0), vec3, quat),
    st.tuples(st.just("pos"), vec3.map(lambda v: 10 * v), st.tuples(sigma, sigma, sigma)),
    st.tuples(st.just("depth"), st.floats(-100, 100), sigma),
    st.tuples(st.just("baro"), st.floats(-100, 100), sigma),
)


@settings(max_examples=150, deadline=None)
@given(st.lists(op, min_size=1, max_size=40))
def test_pure_functions_keep_covariance_spd(ops):
    """Ungated (gate at infinity) updates with any sigma from 1 mm to 100 m and predictions
    over up to 1 s with forces up to 100 m/s^2: P stays symmetric positive definite and x
    finite."""
    params = EkfParams()
    x = np.zeros(9)
    P = np.diag([1.0] * 3 + [0.25] * 3 + [0.04] * 3)
    for o in ops:
        if o[0] == "imu":
            x, P, _, _ = predict(x, P, o[2], o[3], o[1], params)
        elif o[0] == "pos":
            h, H = gen.meas_position(x)
            res = update(x, P, o[1], h, H, np.diag(np.square(o[2])))
            assert res.accepted
            x, P = res.x, res.P
        else:
            fun = gen.meas_depth if o[0] == "depth" else gen.meas_baro
            h, H = fun(x, 0.0)
            res = update(x, P, np.array([o[1]]), h, H, np.array([[o[2] ** 2]]))
            assert res.accepted
            x, P = res.x, res.P
        assert np.all(np.isfinite(x))
        assert _spd(P)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from(["imu", "att", "pos", "usbl", "depth", "baro"]),
            st.floats(-0.05, 0.2),  # time step, negative = out of order
            st.one_of(finite, st.just(NAN), st.just(math.inf)),
            st.floats(-5, 5),
        ),
        min_size=1,
        max_size=60,
    )
)
def test_class_never_nan_and_spd_under_any_stream(stream):
    """Any stream, including NaNs, infinities and time going backwards, through the class."""
    ekf = _ekf(z=0.2)
    t = 1.0
    for kind, dt, junk, v in stream:
        t += dt
        val = junk if abs(junk) > 1e6 or not math.isfinite(junk) else v
        if kind == "imu":
            ekf.process(ImuSample(t, np.zeros(3), np.array([v, val, 9.81])))
        elif kind == "att":
            ekf.process(AttitudeSample(t, np.array([1.0, 0.1 * v, 0.0, val * 0.01])))
        elif kind == "pos":
            ekf.process(PositionFix(t, np.array([v, 0.0, val]), np.full(3, 0.02), "tank"))
        elif kind == "usbl":
            ekf.process(UsblFix(t, np.array([0.0, v, -abs(val)]), np.full(3, 0.05)))
        elif kind == "depth":
            ekf.process(DepthReading(t, val, 0.005))
        else:
            ekf.process(BaroReading(t, val, 0.1))
        assert np.all(np.isfinite(ekf.x))
        assert _spd(ekf.P)
