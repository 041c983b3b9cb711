"""Every aiding source silent for 5 s at the surface crossing: the filter dead-reckons on the
IMU, says so, its error stays inside its own 3-sigma, and it re-converges once the sources
return. Plus the medium gates: a source is refused where it cannot work."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from controllers.measurements import BaroReading, DepthReading, ImuSample, PositionFix, UsblFix
from huauv_stack.companion.ekf import EkfParams, RelativeEkf
from huauv_stack.companion.ekf.synthetic import run_filter, synthetic_flight

N_RUNS = 20
CROSSING_S = 10.91  # where the default route's z passes through the surface
DROP = (CROSSING_S - 2.5, CROSSING_S + 2.5)


def _sigma(trace):
    return np.sqrt(np.einsum("kii->ki", trace.P[:, :3, :3]))


@pytest.fixture(scope="module")
def runs():
    out = []
    for seed in range(N_RUNS):
        dropped = run_filter(synthetic_flight(seed, dropout_s=DROP), RelativeEkf())
        nominal = run_filter(synthetic_flight(seed), RelativeEkf())
        out.append((dropped, nominal))
    return out


def test_route_crosses_surface_inside_window():
    f = synthetic_flight(0)
    k = int(np.argmax(f.truth[:, 2] < 0.0))
    assert DROP[0] < f.t_s[k] < DROP[1]


def test_dropout_error_bounded_by_own_3_sigma(runs):
    """|error| <= 3 sigma per axis through the dropout. For a consistent filter a sample lies
    outside with probability 0.27 %; over 20 runs x 3 axes x 500 samples the fraction outside
    must stay at that level (<= 1 %, allowing for time correlation), and no run may leave
    4 sigma (probability 6e-5 per sample)."""
    ratios = []
    for dropped, _ in runs:
        m = (dropped.t_s >= DROP[0]) & (dropped.t_s < DROP[1])
        ratios.append(np.abs(dropped.error[m, :3]) / _sigma(dropped)[m])
    r = np.array(ratios)
    frac = float(np.mean(r > 3.0))
    worst = r.max(axis=(1, 2))
    print(f"dropout: {frac:.3%} of samples beyond 3 sigma (expected {2 * norm.sf(3):.3%}); "
          f"runs with a sample beyond 3 sigma: {int(np.sum(worst > 3))}/{N_RUNS}; "
          f"worst {worst.max():.2f} sigma")
    assert frac <= 0.01
    assert worst.max() <= 4.0


def test_dropout_grows_covariance_then_reconverges(runs):
    after = []
    for dropped, nominal in runs:
        sd, sn = _sigma(dropped), _sigma(nominal)
        t = dropped.t_s
        before = np.searchsorted(t, DROP[0]) - 1
        end = np.searchsorted(t, DROP[1]) - 1
        # It knows it is dead-reckoning: sigma grows by well over the pre-dropout level.
        assert np.all(sd[end] > 5 * sd[before])
        # Re-convergence: 3 s after the sources return, sigma is back within 10 % of the
        # nominal flight's over the next 3 s (later, single chi-square gate rejections differ
        # between the two flights' noise draws and say nothing about the dropout) ...
        k0, k1 = np.searchsorted(t, DROP[1] + 3.0), np.searchsorted(t, DROP[1] + 6.0)
        assert np.all(sd[k0:k1] <= 1.1 * sn[k0:k1])
        after.append(np.abs(dropped.error[k0:, :3]) / sd[k0:])
    # ... and the error is back inside it, at the rate a consistent filter shows (0.27 %).
    r = np.array(after)
    frac = float(np.mean(r > 3.0))
    print(f"after re-convergence: {frac:.3%} of samples beyond 3 sigma, worst {r.max():.2f}")
    assert frac <= 0.01
    assert r.max() <= 4.0


def test_dead_reckoning_flag_through_the_dropout():
    flight = synthetic_flight(1, dropout_s=DROP)
    ekf = RelativeEkf()
    flags = []
    for m in flight.messages:
        ekf.process(m)
        if isinstance(m, ImuSample):
            flags.append((m.t_s, ekf.dead_reckoning, ekf.medium))
    t = np.array([f[0] for f in flags])
    dr = np.array([f[1] for f in flags])
    # a position source is "available" for 3 of its periods (0.3 s in air)
    assert not dr[(t > 2.0) & (t < DROP[0])].any()
    assert dr[(t > DROP[0] + 0.31) & (t < DROP[1])].all()
    assert not dr[(t > DROP[1] + 1.6) & (t < DROP[1] + 5)].any()  # USBL at 2 Hz: 1.5 s
    media = {f[2] for f in flags}
    assert media == {"air", "surface", "water"}


def _hovering_ekf(z: float) -> RelativeEkf:
    ekf = RelativeEkf(EkfParams())
    P0 = np.diag([0.02**2] * 3 + [0.05**2] * 3 + [0.1**2] * 3)
    ekf.initialize(np.r_[0.0, 0.0, z, np.zeros(6)], P0, 0.0)
    return ekf


def test_medium_gates_refuse_sources_outside_their_medium():
    air = _hovering_ekf(1.5)
    assert not air.update_depth(DepthReading(0.0, 0.5, 0.005))
    assert not air.update_usbl(UsblFix(0.0, np.array([0.0, 0.0, -0.5]), np.full(3, 0.05)))
    assert air.rejected["medium"] == 2
    assert air.update_baro(BaroReading(0.0, 1.5, 0.1))
    assert air.update_position(PositionFix(0.0, np.array([0.0, 0.0, 1.5]), np.full(3, 0.02), "tank"))

    water = _hovering_ekf(-0.8)
    # a baro reading below its port's minimum height is a flooded port
    assert not water.update_baro(BaroReading(0.0, -0.8, 0.1))
    # the fix is above water but the estimate is sure the vehicle is 0.8 m down
    assert not water.update_position(
        PositionFix(0.0, np.array([0.0, 0.0, 0.5]), np.full(3, 0.02), "tank")
    )
    assert water.rejected_by[("baro", "medium")] == 1
    assert water.rejected_by[("position", "medium")] == 1
    assert water.update_depth(DepthReading(0.0, 0.8, 0.005))
    assert water.update_usbl(UsblFix(0.0, np.array([0.0, 0.0, -0.8]), np.full(3, 0.05)))
    np.testing.assert_allclose(water.x, _hovering_ekf(-0.8).x, atol=1e-3)
