"""Seeded procedural scenarios of the same schema, for domain randomisation.

Same tank as the built-ins; a random mix of columns, walls / half walls and pipes, in air and
underwater, kept clear of both task endpoints. The output goes through the same validator as a
file (scenario_to_toml -> parse), so a generated scenario is always a valid scenario file.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np

from sim.scenario import (
    VEHICLE_CLEARANCE_M,
    Box,
    Cylinder,
    Pipe,
    Scenario,
    Tank,
    Task,
    parse_scenario,
    scenario_to_toml,
)

DEFAULT_TANK = Tank(size_xy=(10.0, 10.0), floor_z=-1.5, top_z=4.5, water_z=0.0)
DEFAULT_TASKS = {
    "air-water": Task(start=(0.0, 0.0, 2.5), target=(3.6, -2.4, -1.0)),
    "water-air": Task(start=(3.6, -2.4, -1.0), target=(0.0, 0.0, 2.5)),
}


def _random_obstacle(rng: np.random.Generator, tank: Tank):
    hx, hy = tank.half_xy
    kind = rng.choice(["cylinder", "box", "pipe"], p=[0.35, 0.35, 0.30])
    if kind == "cylinder":
        r = float(rng.uniform(0.2, 0.7))
        c = (float(rng.uniform(-hx + 1, hx - 1)), float(rng.uniform(-hy + 1, hy - 1)))
        full = rng.random() < 0.6
        z0 = tank.floor_z
        z1 = tank.top_z if full else float(rng.uniform(tank.floor_z + 0.5, tank.top_z - 0.5))
        return Cylinder(center=c, radius=r, z=(z0, z1))
    if kind == "box":
        size = (float(rng.uniform(0.8, 3.0)), float(rng.uniform(0.15, 0.4)), float(rng.uniform(0.6, 3.0)))
        zc = float(rng.uniform(tank.floor_z + size[2] / 2, tank.top_z - size[2] / 2))
        c = (float(rng.uniform(-hx + 1.5, hx - 1.5)), float(rng.uniform(-hy + 1.5, hy - 1.5)), zc)
        return Box(center=c, size=size, yaw_deg=float(rng.uniform(0, 180)))
    # pipe: mostly horizontal, sometimes vertical risers
    r = float(rng.uniform(0.08, 0.25))
    if rng.random() < 0.7:
        z = float(rng.uniform(tank.floor_z + 0.3, tank.top_z - 0.5))
        a = float(rng.uniform(0, math.pi))
        c = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2)])
        half = float(rng.uniform(1.5, 4.0))
        d = np.array([math.cos(a), math.sin(a)]) * half
        s, e = np.clip(c - d, -hx + 0.1, hx - 0.1), np.clip(c + d, -hy + 0.1, hy - 0.1)
        return Pipe(start=(float(s[0]), float(s[1]), z), end=(float(e[0]), float(e[1]), z), radius=r)
    x, y = float(rng.uniform(-hx + 1, hx - 1)), float(rng.uniform(-hy + 1, hy - 1))
    return Pipe(start=(x, y, tank.floor_z), end=(x, y, tank.top_z), radius=r)


def generate_scenario(seed: int, n_obstacles: tuple[int, int] = (4, 9), tank: Tank = DEFAULT_TANK) -> Scenario:
    """A random scenario; the same seed gives the same scenario."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(n_obstacles[0], n_obstacles[1] + 1))
    keep_clear = [np.asarray(p) for t in DEFAULT_TASKS.values() for p in (t.start, t.target)]
    obstacles = []
    for _ in range(200):
        if len(obstacles) == n:
            break
        ob = _random_obstacle(rng, tank)
        # endpoints need the vehicle's clearance plus room to manoeuvre away
        if all(ob.signed_distance(p) > VEHICLE_CLEARANCE_M + 0.4 for p in keep_clear):
            obstacles.append(ob)
    hx, hy = tank.half_xy
    scen = Scenario(
        name=f"proc{seed}",
        tank=tank,
        obstacles=tuple(obstacles),
        tasks=dict(DEFAULT_TASKS),
        goal_min=(-hx + 1.0, -hy + 1.0, tank.floor_z + 0.3),
        goal_max=(hx - 1.0, hy - 1.0, tank.top_z - 1.0),
        source=f"<generated seed={seed}>",
    )
    # Through the file validator, so generated and hand-written scenarios obey one schema.
    return parse_scenario(tomllib.loads(scenario_to_toml(scen)), source=scen.source)
