"""The behaviour-based algorithm flies the real env to the target, in both tasks."""

import numpy as np
import pytest

from huauv_stack.bba import BBA, NavContext
from sim.env import NavEnv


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
