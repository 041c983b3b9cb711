"""EKF consistency on the real simulator: NEES and NIS over 50 seeded flights across the water
surface (air -> water -> air), and a 5 s dropout of every aiding source at the surface."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

pytest.importorskip("mujoco")

from ekf_sim_flights import fly  # noqa: E402

N_FLIGHTS = 50
CROSSING = dict(route=[(3.6, -0.8, -0.6), (3.6, 0.0, 0.6)], start=(3.6, 0.0, 0.6))


def _bounds(dof: int, n: int) -> tuple[float, float]:
    lo, hi = chi2.ppf([0.025, 0.975], dof * n) / n
    return float(lo), float(hi)


@pytest.fixture(scope="module")
def campaign():
    return [fly(seed=seed, **CROSSING) for seed in range(N_FLIGHTS)]


def test_flights_cross_the_surface(campaign):
    for f in campaign:
        assert f.reached == 2 and f.contacts == 0
        assert f.truth[:, 2].min() < -0.5 and f.truth[-1, 2] > 0.4


@pytest.mark.parametrize("part,idx,dof", [("full", slice(0, 9), 9), ("position", slice(0, 3), 3)])
def test_sim_nees_within_95_bounds(campaign, part, idx, dof):
    n = min(len(f.t_s) for f in campaign)
    # from 1 s on (the start's v = 0 is known, not drawn), every 0.2 s step
    avg = np.array([f.nees(idx)[5:n] for f in campaign]).mean(0)
    lo, hi = _bounds(dof, N_FLIGHTS)
    print(f"sim NEES({part}) over {N_FLIGHTS} flights: {avg.mean():.3f} in [{lo:.3f}, {hi:.3f}]; "
          f"{np.mean((avg >= lo) & (avg <= hi)):.0%} of steps inside")
    assert lo <= avg.mean() <= hi


@pytest.mark.parametrize("source,dof", [("position", 3), ("usbl", 3), ("depth", 1), ("baro", 1)])
def test_sim_nis_within_95_bounds(campaign, source, dof):
    runs = [[i.d2 for i in f.ekf.innovation_log if i.source == source] for f in campaign]
    n = min(len(r) for r in runs)
    assert n >= 8
    avg = np.array([r[:n] for r in runs]).mean(0)
    lo, hi = _bounds(dof, N_FLIGHTS)
    print(f"sim NIS({source}): {avg.mean():.3f} in [{lo:.3f}, {hi:.3f}] over {n} updates/flight")
    assert lo <= avg.mean() <= hi


def test_sim_dropout_at_surface_bounded_and_reconverges():
    """All aiding sources dropped for 5 s from 0.6 m above the surface (the vehicle descends
    through it, to about -0.5 m): |error| stays within the filter's 3 sigma (at the rate of a
    consistent filter: <= 1 % of samples beyond, none beyond 4 sigma, over 20 flights), and
    3 s after the sources return its sigma is back within 10 % of the undisturbed filter's,
    which ran on the same messages."""
    ratios, worst_end = [], 0.0
    for seed in range(20):
        nominal, dropped = fly(
            [(3.6, -1.0, -0.8), (3.6, 0.0, 1.2)], (3.6, 0.0, 1.2), seed, dropout_below_z=0.6
        )
        t0, t1 = dropped.dropout_s
        t = dropped.t_s
        m = (t >= t0) & (t < t1)
        z = dropped.truth[m, 2]
        assert z.max() > 0.3 and z.min() < -0.3  # the window spans the crossing
        sd = np.sqrt(np.einsum("kii->ki", dropped.P[:, :3, :3]))
        sn = np.sqrt(np.einsum("kii->ki", nominal.P[:, :3, :3]))
        # it says it is dead-reckoning (after the 0.3 s availability timeout) until USBL is back
        assert dropped.dead_reckoning[(t > t0 + 0.3) & (t < t1)].all()
        assert not dropped.dead_reckoning[(t > t1 + 1.5) & (t < t1 + 6.0)].any()
        # its sigma grows through the dropout, past the undisturbed filter's
        assert np.all(sd[m][-1] > 5 * sd[m][0]) and np.all(sd[m][-1] > 2 * sn[m][-1])
        ratios.append(np.abs(dropped.error[m, :3]) / sd[m])
        worst_end = max(worst_end, float(np.abs(dropped.error[m][-1, :3]).max()))
        k0, k1 = np.searchsorted(t, t1 + 3.0), np.searchsorted(t, t1 + 6.0)
        assert k1 > k0
        assert np.all(sd[k0:k1] <= 1.1 * sn[k0:k1])
        assert np.all(np.abs(dropped.error[k0:k1, :3]) <= 4 * sd[k0:k1])
    r = np.concatenate(ratios)
    print(f"sim dropout: {np.mean(r > 3):.2%} of samples beyond 3 sigma, worst {r.max():.2f} "
          f"sigma; largest error at the end of the dropout {worst_end:.3f} m")
    assert np.mean(r > 3) <= 0.01
    assert r.max() <= 4.0
