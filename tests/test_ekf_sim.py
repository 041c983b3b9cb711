"""The EKF on the real simulator (MuJoCo, medium physics, nav sensors with the tank noise
profile): position RMSE over full air -> water -> air flights in env1, and the env's
localization="ekf" path."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from ekf_sim_flights import fly  # noqa: E402

# env1's air-water task start, then its target (3.6, -2.4, -1.0) by way of a point clear of the
# (2, -2) column, and back to the start (the water-air task's target).
START = (0.0, 0.0, 2.5)
ROUTE = [(3.6, 0.0, 1.0), (3.6, -2.4, -1.0), (3.6, 0.0, 1.0), (0.0, 0.0, 2.5)]


@pytest.fixture(scope="module")
def flights():
    return [fly(ROUTE, START, seed) for seed in range(5)]


def test_full_flight_position_rmse_below_15cm(flights):
    for seed, f in enumerate(flights):
        z = f.truth[:, 2]
        assert f.reached == len(ROUTE) and f.contacts == 0
        assert z.min() < -0.95 and z.max() > 2.4  # really air -> water -> air
        air, water = z > 0.1, z < -0.1
        print(
            f"seed {seed}: {f.t_s[-1]:.1f} s flight, position RMSE {f.rmse():.3f} m "
            f"(air {f.rmse(air):.3f}, water {f.rmse(water):.3f}, "
            f"surface band {f.rmse(~air & ~water):.3f}); position NEES mean "
            f"{f.nees(slice(0, 3)).mean():.2f}; max |error| {np.abs(f.error[:, :3]).max():.3f} m"
        )
        assert f.rmse() < 0.15
        assert np.all(np.isfinite(f.x))


def test_accel_bias_estimated(flights):
    """By the end of each flight the bias estimate is within 3 sigma of the sim's bias, and
    far better than the turn-on spread (0.196 m/s^2)."""
    for f in flights:
        e = f.error[-1, 6:9]
        sd = np.sqrt(np.diag(f.P[-1])[6:9])
        assert np.all(np.abs(e) <= 3 * sd)
        assert np.all(sd < 0.1)


def test_env_runs_with_ekf_localization():
    """huauv/Nav-v0 with localization="ekf": the observation's target values come from the
    filter, which tracks the truth; success is still judged on the truth."""
    from huauv_stack.learn.env import NavEnv

    env = NavEnv(scenario="env1", task="air-water", localization="ekf")
    obs, info = env.reset(seed=3)
    errs = []
    for _ in range(60):  # 12 s: forward and down towards the target
        obs, reward, terminated, truncated, info = env.step(np.array([0.6, -0.8, 0.0]))
        assert np.all(np.isfinite(obs))
        errs.append(np.linalg.norm(env._estimate.position_m - env.sim.d.qpos[0:3]))
        if terminated or truncated:
            break
    assert len(errs) >= 20
    assert max(errs) < 0.3 and float(np.sqrt(np.mean(np.square(errs)))) < 0.15
