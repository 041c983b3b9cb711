"""The behaviour-based algorithm flies the real env to the target, in both tasks."""

import numpy as np
import pytest

from huauv_stack.companion.bba import BBA, NavContext
from huauv_stack.learn.env import NavEnv


@pytest.mark.parametrize("task", ["air-water", "water-air"])
def test_bba_reaches_target_in_env1(task):
    env = NavEnv(scenario="env1", task=task, wind=True)
    bba = BBA()
    obs, info = env.reset(seed=0)
    for _ in range(500):
        ctx = NavContext(info["range_sensor"], float(info["position_m"][2]))
        obs, r, term, trunc, info = env.step(bba.act(obs, ctx))
        if term or trunc:
            break
    assert info["arrived"], info
    assert info["t_air_s"] > 0 and info["t_water_s"] > 0  # it crossed the surface
    assert np.linalg.norm(info["position_m"] - env.scenario.task(task).target) < 0.5


def test_glide_variant_ignores_altitude_is_memoryless_and_is_faster_air_to_water():
    """bba-glide's decisions come from the observation alone (the altitude in the context
    changes nothing, and it keeps no state), and gliding down on the way beats level flight
    then descent."""
    from huauv_stack.companion.bba import BbaParams
    from huauv_stack.learn.evaluation import run_row

    glide = BBA(BbaParams(glide=True))
    env = NavEnv(scenario="env1", task="air-water")
    obs, info = env.reset(seed=0)
    a_high = glide.act(obs, NavContext("lidar", 2.5))
    glide.reset()
    assert np.array_equal(a_high, glide.act(obs, NavContext("lidar", -0.7)))
    # the straight glide toward 1.3 m above the target (3.5 m below, 4.33 m away): about
    # -2.2 m x 0.25 m/s / 4.08 m = -0.135 m/s, i.e. -0.54 in policy units
    assert a_high[1] == pytest.approx(-2.2 * 0.25 / (4.327 - 0.25) / 0.25, abs=0.02)
    # and it has no memory: after a flight, its action on an observation is a fresh BBA's
    for _ in range(60):
        obs, _r, term, trunc, info = env.step(glide.act(obs, NavContext(info["range_sensor"], 1.0)))
    ctx = NavContext("lidar", 1.0)
    assert np.array_equal(glide.act(obs, ctx), BBA(BbaParams(glide=True)).act(obs, ctx))
    rows = {p: run_row(p, "env1", "air-water", trials=3, seed=0, progress=False)[0] for p in ("bba", "bba-glide")}
    assert rows["bba-glide"]["successes"] == rows["bba"]["successes"] == 3
    mission = {p: r["t_air_mean"] + r["t_water_mean"] for p, r in rows.items()}
    assert mission["bba-glide"] < mission["bba"] - 4.0, mission
