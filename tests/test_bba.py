"""The behaviour-based algorithm flies the real env to the target, in both tasks."""

import numpy as np
import pytest

from huauv_stack.bba import BBA, NavContext
from huauv_stack.evaluation import run_row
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


def test_eval_row_json_fields():
    row, results = run_row("bba", "env1", "air-water", trials=3, seed=0, workers=1, progress=False)
    assert set(row) == {
        "scenario", "task", "policy", "trials", "successes", "collisions", "timeouts", "t_air_mean",
        "t_air_std", "t_water_mean", "t_water_std", "localization", "seed",
    }
    assert row["trials"] == 3 and row["successes"] + row["collisions"] + row["timeouts"] == 3
    assert row["successes"] == 3
    assert 20.0 < row["t_air_mean"] < 60.0
