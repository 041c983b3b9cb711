"""Actions that mean the same in both media (issue 12), measured in the env: each action entry
held at its bound, the steady figure as a fraction of the documented one (0.25 m/s forward at
constant altitude/depth, 0.25 m/s vertical, 0.25 rad yaw change per 0.2 s step).

    .venv/bin/python -m pytest -s tests/test_env_actions.py   # prints the table
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.rotation import wrap_pi, yaw_of_quat
from huauv_stack.companion import observation as ob
from huauv_stack.learn.env import NavEnv

START = {"air": (-3.5, 0.0, 2.0), "water": (-3.5, 0.0, -0.6)}
# (name, action, steps held, measured over the last k steps, start depth override)
ENTRIES = [
    ("forward", (1.0, 0.0, 0.0), 15, 5, None),
    ("up", (-1.0, 1.0, 0.0), 10, 4, None),
    ("down", (-1.0, -1.0, 0.0), 10, 4, {"water": (-3.5, 0.0, -0.3)}),
    ("yaw left", (-1.0, 0.0, 1.0), 30, 10, None),
    ("yaw right", (-1.0, 0.0, -1.0), 30, 10, None),
]
FLOOR = {("air", "forward"): 0.9, ("water", "forward"): 0.8}  # the bounds; else 0.9


def held(start, action, steps, tail) -> dict[str, float]:
    env = NavEnv(scenario="env1", task="air-water", sensor_noise=False)
    env.reset(seed=0, options={"start": start, "yaw_rad": 0.0, "target": (4.5, 0.0, start[2])})
    pos, yaws = [], []
    for _ in range(steps):
        _, _, term, _, info = env.step(np.asarray(action, float))
        assert not term, info
        pos.append(env.sim.d.qpos[0:3].copy())
        yaws.append(yaw_of_quat(env.sim.d.qpos[3:7]))
    pos = np.asarray(pos[-tail - 1:])
    yaws = yaws[-tail - 1:]
    v = np.diff(pos, axis=0) / ob.STEP_S
    heading = np.array([[math.cos(y), math.sin(y)] for y in yaws[1:]])
    return {
        "forward": float(np.mean(np.sum(v[:, :2] * heading, axis=1))) / ob.MAX_FORWARD_MPS,
        "vertical": float(np.mean(v[:, 2])) / ob.MAX_VERTICAL_MPS,
        "yaw": float(np.mean([wrap_pi(b - a) for a, b in zip(yaws[:-1], yaws[1:], strict=True)]))
        / ob.MAX_YAW_STEP_RAD,
    }


@pytest.mark.parametrize("medium", ["air", "water"])
@pytest.mark.parametrize("entry", ENTRIES, ids=[e[0] for e in ENTRIES])
def test_full_action_gives_its_documented_effect(medium, entry):
    name, action, steps, tail, starts = entry
    start = (starts or {}).get(medium, START[medium])
    m = held(start, action, steps, tail)
    key = "forward" if name == "forward" else "yaw" if name.startswith("yaw") else "vertical"
    sign = -1.0 if name in ("down", "yaw right") else 1.0
    frac = sign * m[key]
    print(f"\n{medium:>5} {name:<9}: {100 * frac:5.1f} % of the documented figure "
          f"(others: {', '.join(f'{k} {100 * v:+.1f} %' for k, v in m.items() if k != key)})")
    assert frac >= FLOOR.get((medium, name), 0.9)
    assert frac <= 1.1  # not more than asked either
    if name == "forward":  # at constant altitude / depth
        assert abs(m["vertical"]) < 0.1
