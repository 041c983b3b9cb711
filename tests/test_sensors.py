"""LIDAR, sonar and navigation sensors against analytic geometry, in the real MuJoCo scene."""

import math

import numpy as np
import pytest

from controllers.measurements import BaroReading, DepthReading, ImuSample, PositionFix, UsblFix
from sim.sensors import LIDAR_BEAMS, LIDAR_OBS_IDX, SONAR_BEAMS, SONAR_BINS, reduce_to_obs
from sim.simulator import SimConfig, Simulator

LIDAR_SIGMA = 0.02
# Sonar: range from the strongest of 2 cm bins; beam spread over +-7.5 deg elevation adds
# up to R (1/cos 7.5 deg - 1) = 0.86 % of range.
def sonar_tol(r):
    return 2 * 0.02 + 0.0086 * r


@pytest.fixture()
def sim(env1):
    return Simulator(env1, SimConfig(nav_sensors=False), seed=3)


def hold(sim, pos, yaw=0.0):
    sim.reset(pos, yaw_rad=yaw, rotor_speed_radps=0.0)
    sim.freeze()


def test_lidar_wall_distance(sim):
    hold(sim, (0.0, 0.0, 3.0))
    r = sim.lidar_scan()
    assert r.shape == (LIDAR_BEAMS,)
    ahead = r[LIDAR_BEAMS // 2]
    # lidar site is on the hull centre line; the +x wall's inner face is at x = 5
    assert ahead == pytest.approx(5.0, abs=3 * LIDAR_SIGMA)
    # a beam 30 deg off axis hits the same wall at 5 / cos 30
    i30 = LIDAR_BEAMS // 2 + 120
    assert r[i30] == pytest.approx(5.0 / math.cos(math.radians(30)), abs=3 * LIDAR_SIGMA)


def test_lidar_column_distance(sim):
    hold(sim, (0.0, 0.0, 3.0), yaw=math.radians(45))
    ahead = sim.lidar_scan()[LIDAR_BEAMS // 2]
    assert ahead == pytest.approx(2 * math.sqrt(2) - 0.6, abs=3 * LIDAR_SIGMA)


def test_lidar_noise_matches_stated_sigma(sim):
    hold(sim, (0.0, 0.0, 3.0))
    samples = np.array([sim.lidar_scan()[LIDAR_BEAMS // 2] for _ in range(400)])
    assert samples.std() == pytest.approx(LIDAR_SIGMA, rel=0.2)


def test_sonar_wall_and_column(sim):
    hold(sim, (0.0, 0.0, -0.75))
    r, img = sim.sonar_scan(image=True)
    assert r.shape == (SONAR_BEAMS,) and img.shape == (SONAR_BEAMS, SONAR_BINS)
    site_x = sim.d.site_xpos[sim.ranges.sonar_site][0]
    expect = 5.0 - site_x
    ahead = 0.5 * (r[127] + r[128])
    assert ahead == pytest.approx(expect, abs=sonar_tol(expect))
    hold(sim, (0.0, 0.0, -0.75), yaw=math.radians(45))
    r = sim.sonar_scan()
    d_site = np.linalg.norm(sim.d.site_xpos[sim.ranges.sonar_site][:2])
    expect = 2 * math.sqrt(2) - 0.6 - d_site
    assert 0.5 * (r[127] + r[128]) == pytest.approx(expect, abs=sonar_tol(expect))


def test_sonar_fast_path_agrees_with_image(sim):
    hold(sim, (0.5, -0.5, -0.75), yaw=0.3)
    full = sim.sonar_scan(full=True)
    fast = sim.sonar_scan(full=False)
    from sim.sensors import SONAR_OBS_IDX

    np.testing.assert_allclose(fast, full[SONAR_OBS_IDX], atol=sonar_tol(10))


def test_lidar_dead_underwater_and_sonar_dead_in_air(sim):
    hold(sim, (0.0, 0.0, -0.75))
    assert np.all(np.isnan(sim.lidar_scan()))
    assert np.isfinite(sim.sonar_scan()).sum() > 200
    hold(sim, (0.0, 0.0, 2.0))
    assert np.all(np.isnan(sim.sonar_scan()))
    assert np.isfinite(sim.lidar_scan()).sum() > 1000


def test_reduce_to_20_ranges(sim):
    hold(sim, (0.0, 0.0, 3.0))
    full = sim.lidar_scan()
    obs = reduce_to_obs(full, 10.0)
    assert obs.shape == (20,)
    np.testing.assert_allclose(obs, np.nan_to_num(full[LIDAR_OBS_IDX], nan=10.0))
    # 13.5 deg apart, symmetric about straight ahead
    ang = np.linspace(-135, 135, LIDAR_BEAMS)[LIDAR_OBS_IDX]
    np.testing.assert_allclose(np.diff(ang), 13.5)
    assert ang[0] == pytest.approx(-ang[-1])
    rr, kind = sim.obs_ranges()
    assert kind == "lidar" and rr.shape == (20,) and np.all(rr <= 10.0)


def test_nav_sensors_gated_by_medium(env1):
    sim = Simulator(env1, SimConfig(nav_sensors=True), seed=1)
    for z, air in ((2.0, True), (-0.8, False)):
        sim.reset((0.0, 0.0, z), rotor_speed_radps=0.0)
        sim.freeze()
        sim.step(1.0)
        ms = sim.drain_measurements()
        kinds = {type(m) for m in ms}
        assert ImuSample in kinds
        assert (PositionFix in kinds) == air and (BaroReading in kinds) == air
        assert (UsblFix in kinds) != air and (DepthReading in kinds) != air
        imu = [m for m in ms if isinstance(m, ImuSample)]
        assert len(imu) == 100  # 100 Hz
        # at rest the accelerometer reads +g up (bias within its turn-on sigma)
        acc = np.mean([m.accel_mps2 for m in imu], axis=0)
        assert acc[2] == pytest.approx(9.81, abs=3 * 0.196 + 0.05)
        if air:
            fixes = [m for m in ms if isinstance(m, PositionFix)]
            assert len(fixes) == 10
            err = np.array([f.position_m - (0, 0, z) for f in fixes])
            assert np.abs(err).max() < 4 * 0.02
        else:
            depths = [m.depth_m for m in ms if isinstance(m, DepthReading)]
            assert np.mean(depths) == pytest.approx(0.8, abs=0.005)
