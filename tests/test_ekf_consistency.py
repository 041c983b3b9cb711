"""NEES / NIS consistency over 50 seeded synthetic air -> water -> air flights (noise drawn from
the controllers.noise profiles), Bar-Shalom's N-run test: at each sampled time the NEES averaged over the
runs is chi-square(N n) / N if the filter is consistent; its average over the flight must lie
inside the two-sided 95 % bounds of that distribution, and so must the run-averaged NIS of every
aiding source."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from huauv_stack.companion.ekf import EkfParams, RelativeEkf
from huauv_stack.companion.ekf.synthetic import run_filter, synthetic_flight

N_RUNS = 50
SAMPLE_EVERY = 100  # IMU steps: 1 Hz at the tank profile's 100 Hz IMU


def _bounds(n_dof: int, n_runs: int) -> tuple[float, float]:
    lo, hi = chi2.ppf([0.025, 0.975], n_runs * n_dof) / n_runs
    return float(lo), float(hi)


def _campaign(noise: str, n_runs: int):
    nees, nees_pos, nis, rmse = [], [], {}, []
    for seed in range(n_runs):
        flight = synthetic_flight(seed, noise)
        tr = run_filter(flight, RelativeEkf(EkfParams.from_profile(noise)))
        keep = tr.t_s >= 1.0  # after the first second (v0 = 0 is known, not random)
        nees.append(tr.nees()[keep][::SAMPLE_EVERY])
        nees_pos.append(tr.nees(slice(0, 3))[keep][::SAMPLE_EVERY])
        rmse.append(float(np.sqrt(np.mean(np.sum(tr.error[:, :3] ** 2, 1)))))
        for src, rows in tr.nis.items():
            nis.setdefault(src, []).append(np.array([d2 for _, d2, _ in rows]))
    return np.array(nees), np.array(nees_pos), nis, np.array(rmse)


@pytest.fixture(scope="module")
def tank():
    return _campaign("tank", N_RUNS)


def test_nees_full_state_within_95_bounds(tank):
    nees, _, _, _ = tank
    avg = nees.mean(0)  # over runs, per sampled time
    lo, hi = _bounds(9, N_RUNS)
    print(f"NEES(9) run-avg over time: {avg.mean():.3f} in [{lo:.3f}, {hi:.3f}]; "
          f"{np.mean((avg >= lo) & (avg <= hi)):.1%} of sampled times inside")
    assert lo <= avg.mean() <= hi
    assert np.all(np.isfinite(nees))


def test_nees_position_within_95_bounds(tank):
    _, nees_pos, _, _ = tank
    avg = nees_pos.mean(0)
    lo, hi = _bounds(3, N_RUNS)
    print(f"NEES(pos) run-avg over time: {avg.mean():.3f} in [{lo:.3f}, {hi:.3f}]")
    assert lo <= avg.mean() <= hi


@pytest.mark.parametrize("source,dof", [("position", 3), ("usbl", 3), ("depth", 1), ("baro", 1)])
def test_nis_within_95_bounds(tank, source, dof):
    _, _, nis, _ = tank
    runs = nis[source]
    n = min(len(r) for r in runs)
    assert n >= 20, f"{source}: only {n} updates per flight"
    avg = np.array([r[:n] for r in runs]).mean(0)
    lo, hi = _bounds(dof, N_RUNS)
    print(f"NIS({source}) run-avg: {avg.mean():.3f} in [{lo:.3f}, {hi:.3f}] over {n} updates")
    assert lo <= avg.mean() <= hi


def test_synthetic_position_rmse_tank(tank):
    rmse = tank[3]
    print(f"synthetic tank-profile position RMSE: median {np.median(rmse):.3f} m, "
          f"max {rmse.max():.3f} m over {len(rmse)} flights")
    assert rmse.max() < 0.15


def test_gnss_profile_consistent():
    """The outdoor profile (1.5 m / 3 m GNSS at 5 Hz) is just as consistent, over 20 runs."""
    n_runs = 20
    nees, _, nis, rmse = _campaign("gnss", n_runs)
    lo, hi = _bounds(9, n_runs)
    avg = nees.mean(0).mean()
    print(f"GNSS NEES(9): {avg:.3f} in [{lo:.3f}, {hi:.3f}], RMSE median {np.median(rmse):.3f} m")
    assert lo <= avg <= hi
    n = min(len(r) for r in nis["position"])
    avg_nis = np.array([r[:n] for r in nis["position"]]).mean(0).mean()
    lo3, hi3 = _bounds(3, n_runs)
    assert lo3 <= avg_nis <= hi3
