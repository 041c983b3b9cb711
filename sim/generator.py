"""Seeded procedural scenarios of the one schema (docs/scenarios.md), and the three suites.

What a real structure puts in a hybrid vehicle's way, placed ACROSS the start-to-target line of
each task (the failure pattern of issue 16: a wall face or a pile field met head on) and as
clutter elsewhere:

- ``wall``: a full-height wall (floor to top) across the line, with a way round one end;
- ``half_wall``: a wall that leaves height free: a band in air (env2's kind) or a quay wall from
  the floor to a top in air, below the tank's top;
- ``underwater_wall``: from the floor to below (or just through) the surface;
- ``narrow_gap``: two full-height walls in line across the path, 1.6 to 2.4 m apart;
- ``pile_field``: a grid of piles (a pier's), 1.5 m or more apart edge to edge;
- ``pipe_air`` / ``pipe_water``: horizontal pipes or pipe racks above or below the surface;
- ``floating``: pontoons, buoys and booms at the waterline;
- ``riser``: a vertical column (env1's kind).

Tanks and basins from 6 to 20 m a side, 1.2 to 3 m of water, 3 to 5 m of air (a quarter of the
seeds keep the paper's 10 x 10 m tank); starts and targets anywhere in the tank (sometimes the
paper's), 2 to 13 m apart horizontally, so a mission takes up to most of the 500 steps.

Every endpoint keeps ENDPOINT_CLEARANCE_M from every obstacle, except for the structures that
`generate(seed, beside_fraction)` stands beside an endpoint (a training option, docs/scenarios.md
"Structures beside an endpoint"; the suites are made without them); separate features stand at least
STRUCTURE_GAP_M (1.4 m) apart (no walls crossing into traps); and every feature is kept only if
both tasks stay reachable in principle: on a voxel grid (VOXEL_M) the free voxels (clearance to
obstacles and tank >= PASSAGE_CLEARANCE_M, more than the 0.5 m collision range) must connect
each start to its target. The output goes through the file validator (scenario_to_toml ->
parse_scenario), so a generated scenario is always a valid scenario file.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from sim.model import sensor_sites_body_m
from sim.scenario import (
    TASKS,
    Box,
    Cylinder,
    Obstacle,
    Pipe,
    Scenario,
    Tank,
    Task,
    parse_scenario,
    scenario_to_toml,
)

PAPER_TANK = Tank(size_xy=(10.0, 10.0), floor_z=-1.5, top_z=4.5, water_z=0.0)
PAPER_TASKS = {
    "air-water": Task(start=(0.0, 0.0, 2.5), target=(3.6, -2.4, -1.0)),
    "water-air": Task(start=(3.6, -2.4, -1.0), target=(0.0, 0.0, 2.5)),
}
DEFAULT_TANK = PAPER_TANK  # (kept name)
DEFAULT_TASKS = PAPER_TASKS

FEATURES = ("wall", "half_wall", "underwater_wall", "narrow_gap", "pile_field", "pipe_air", "pipe_water",
            "floating", "riser")
WALL_FEATURES = ("wall", "half_wall", "underwater_wall", "narrow_gap")  # the wall faces

ENDPOINT_CLEARANCE_M = 0.8  # every obstacle this far from every start and target
# generate(seed, beside_fraction > 0) only: a structure whose surface is this far from an endpoint
# (env2's water-air start is 0.67 m from its underwater pipe; the supervisor's floor is 0.6 m)
BESIDE_CLEARANCE_M = (0.6, 0.8)
# and at least this far from other structures: twice the 0.5 m collision range, less than
# STRUCTURE_GAP_M, since an endpoint often has a feature 0.8-1.5 m away (reachability still holds)
BESIDE_GAP_M = 1.0
# and no sensor closer to it than this at any yaw, so that no start reads a collision (a range
# under 0.5 m) at reset: the sonar sits 0.245 m ahead of the centre (sim/model.py)
BESIDE_SENSOR_M = 0.55
BESIDE_STREAM = 1  # generate's second RNG stream, default_rng((seed, BESIDE_STREAM))
PASSAGE_CLEARANCE_M = 0.7  # a free voxel: this far from obstacles and tank (collision range 0.5 m)
VOXEL_M = 0.25
TANK_SIDE_M = (6.0, 20.0)
WATER_DEPTH_M = (1.2, 3.0)
AIR_HEIGHT_M = (3.0, 5.0)
HORIZONTAL_DISTANCE_M = (2.0, 13.0)  # start to target; 13 m: ~340 steps of the 500 in an empty tank
GAP_WIDTH_M = (1.6, 2.4)  # narrow gaps (bba's corridor is 1.3 m wide)
PILE_EDGE_GAP_M = 1.5  # the least free width between two piles
STRUCTURE_GAP_M = 2 * PASSAGE_CLEARANCE_M  # separate features stand at least this far apart


@dataclass(frozen=True)
class Feature:
    """One placed feature: its kind, what it was placed for ("across:TASK" or "clutter") and
    how many primitives (obstacles of the schema) it added."""

    kind: str
    role: str
    n_obstacles: int


@dataclass(frozen=True)
class Generated:
    scenario: Scenario
    features: tuple[Feature, ...]
    seed: int


@dataclass(frozen=True)
class Suite:
    """Seeds first_seed .. first_seed + count - 1; `reserved` is the seed range no other suite
    may use (the train suite may grow inside it)."""

    name: str
    first_seed: int
    count: int
    reserved: range
    purpose: str

    @property
    def seeds(self) -> range:
        return range(self.first_seed, self.first_seed + self.count)


SUITES = {
    "train": Suite("train", 1000, 2000, range(1000, 500_000),
                   "training; NavEnv(randomize_scenarios=N) trains over seeds 1000 .. 1000 + N - 1"),
    "validation": Suite("validation", 500_000, 40, range(500_000, 600_000),
                        "checkpoint and recipe selection"),
    "test": Suite("test", 900_000, 60, range(900_000, 1_000_000),
                  "reported only, never used for a decision"),
}


def suite(name: str) -> Suite:
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r} (suites: {', '.join(SUITES)})")
    return SUITES[name]


def suite_scenarios(name: str, count: int | None = None) -> list[Scenario]:
    """The suite's scenarios in seed order (the first `count` of them when given)."""
    seeds = suite(name).seeds
    if count is not None:
        seeds = seeds[:count]
    return [generate_scenario(s) for s in seeds]


def suite_of_seed(seed: int) -> str | None:
    for s in SUITES.values():
        if seed in s.reserved:
            return s.name
    return None


# --- vectorised signed distances (the same formulas as sim/scenario.py's, for (N, 3) points) ----


def signed_distances_m(ob: Obstacle, p: np.ndarray) -> np.ndarray:
    """The obstacle's signed distance (m, negative inside) at each of the (N, 3) points p."""
    if isinstance(ob, Cylinder):
        radial = np.hypot(p[:, 0] - ob.center[0], p[:, 1] - ob.center[1]) - ob.radius
        axial = np.maximum(ob.z[0] - p[:, 2], p[:, 2] - ob.z[1])
        both = (radial > 0) & (axial > 0)
        return np.where(both, np.hypot(radial, axial), np.maximum(radial, axial))
    if isinstance(ob, Box):
        c, s = math.cos(math.radians(ob.yaw_deg)), math.sin(math.radians(ob.yaw_deg))
        d = p - np.asarray(ob.center)
        local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)
        q = np.abs(local) - np.asarray(ob.size) / 2.0
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
    a, b = np.asarray(ob.start), np.asarray(ob.end)
    ab = b - a
    t = np.clip((p - a) @ ab / float(ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1) - ob.radius


def aabb(ob: Obstacle) -> tuple[np.ndarray, np.ndarray]:
    """(lowest corner, highest corner) of the obstacle's axis-aligned bounding box, world m."""
    if isinstance(ob, Cylinder):
        return (np.array([ob.center[0] - ob.radius, ob.center[1] - ob.radius, ob.z[0]]),
                np.array([ob.center[0] + ob.radius, ob.center[1] + ob.radius, ob.z[1]]))
    if isinstance(ob, Box):
        pts = _box_corners(ob)
        return pts.min(axis=0), pts.max(axis=0)
    pts = np.array([ob.start, ob.end])
    return pts.min(axis=0) - ob.radius, pts.max(axis=0) + ob.radius


def _box_corners(ob: Box) -> np.ndarray:
    c, s = math.cos(math.radians(ob.yaw_deg)), math.sin(math.radians(ob.yaw_deg))
    hx, hy, hz = (v / 2 for v in ob.size)
    out = []
    for lx in (-hx, hx):
        for ly in (-hy, hy):
            for lz in (-hz, hz):
                out.append((ob.center[0] + c * lx - s * ly, ob.center[1] + s * lx + c * ly, ob.center[2] + lz))
    return np.array(out)


def _inside_tank(ob: Obstacle, tank: Tank) -> bool:
    """A box's corners, a column's ends and rim, a pipe's end points inside the tank."""
    if isinstance(ob, Pipe):
        pts = np.array([ob.start, ob.end])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
    else:
        lo, hi = aabb(ob)
    hx, hy = tank.half_xy
    e = 1e-6
    return bool(lo[0] >= -hx - e and hi[0] <= hx + e and lo[1] >= -hy - e and hi[1] <= hy + e
                and lo[2] >= tank.floor_z - e and hi[2] <= tank.top_z + e)


def crosses_segment(ob: Obstacle, a, b, samples: int = 400) -> bool:
    """Whether the straight segment a -> b passes through the obstacle."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    pts = a + np.linspace(0.0, 1.0, samples)[:, None] * (b - a)
    return bool(signed_distances_m(ob, pts).min() < 0.0)


# --- reachability on a voxel grid --------------------------------------------------------------


class _FreeSpace:
    """Voxels whose centres keep PASSAGE_CLEARANCE_M from the tank and from every obstacle."""

    def __init__(self, tank: Tank) -> None:
        hx, hy = tank.half_xy
        self.axes = [np.arange(-hx + VOXEL_M / 2, hx, VOXEL_M), np.arange(-hy + VOXEL_M / 2, hy, VOXEL_M),
                     np.arange(tank.floor_z + VOXEL_M / 2, tank.top_z, VOXEL_M)]
        gx, gy, gz = np.meshgrid(*self.axes, indexing="ij")
        m = PASSAGE_CLEARANCE_M
        self.free = ((hx - np.abs(gx) >= m) & (hy - np.abs(gy) >= m)
                     & (gz - tank.floor_z >= m) & (tank.top_z - gz >= m))

    def _index_range(self, axis: int, lo: float, hi: float) -> slice:
        ax = self.axes[axis]
        return slice(int(np.searchsorted(ax, lo, "left")), int(np.searchsorted(ax, hi, "right")))

    def with_obstacles(self, obs: list[Obstacle]) -> np.ndarray:
        free = self.free.copy()
        m = PASSAGE_CLEARANCE_M
        for ob in obs:
            lo, hi = aabb(ob)
            sl = tuple(self._index_range(i, lo[i] - m, hi[i] + m) for i in range(3))
            sub = np.meshgrid(*(self.axes[i][sl[i]] for i in range(3)), indexing="ij")
            if sub[0].size == 0:
                continue
            pts = np.stack([g.ravel() for g in sub], axis=1)
            free[sl] &= (signed_distances_m(ob, pts) >= m).reshape(sub[0].shape)
        return free

    def occupied(self, obs: list[Obstacle], inflate_m: float) -> np.ndarray:
        """Voxels within inflate_m of any of the obstacles."""
        occ = np.zeros_like(self.free)
        for ob in obs:
            lo, hi = aabb(ob)
            sl = tuple(self._index_range(i, lo[i] - inflate_m, hi[i] + inflate_m) for i in range(3))
            sub = np.meshgrid(*(self.axes[i][sl[i]] for i in range(3)), indexing="ij")
            if sub[0].size == 0:
                continue
            pts = np.stack([g.ravel() for g in sub], axis=1)
            occ[sl] |= (signed_distances_m(ob, pts) < inflate_m).reshape(sub[0].shape)
        return occ

    def _labels_near(self, labels: np.ndarray, p, radius: float = 0.4) -> set[int]:
        sl = tuple(self._index_range(i, p[i] - radius, p[i] + radius) for i in range(3))
        vals = labels[sl]
        return set(np.unique(vals[vals > 0]).tolist())

    def connected(self, free: np.ndarray, tasks: dict[str, Task]) -> bool:
        labels, _ = ndimage.label(free)
        return all(self._labels_near(labels, t.start) & self._labels_near(labels, t.target) for t in tasks.values())


# --- drawing ---------------------------------------------------------------------------------


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _draw_tank(rng: np.random.Generator) -> Tank:
    if rng.random() < 0.25:
        return PAPER_TANK
    sx, sy = (round(_u(rng, *TANK_SIDE_M) * 2) / 2 for _ in range(2))
    depth = round(_u(rng, *WATER_DEPTH_M), 2)
    air = round(_u(rng, *AIR_HEIGHT_M), 2)
    return Tank(size_xy=(sx, sy), floor_z=-depth, top_z=air, water_z=0.0)


def _air_z(rng, tank: Tank) -> float:
    return _u(rng, tank.water_z + 0.8, min(tank.top_z - 0.8, tank.water_z + 3.0))


def _water_z(rng, tank: Tank) -> float:
    return _u(rng, tank.floor_z + 0.5, tank.water_z - 0.5)


def _draw_pair(rng: np.random.Generator, tank: Tank) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(a point in air, a point in water), horizontally 2 to 13 m apart, 1 m inside the walls."""
    hx, hy = (h - 1.0 for h in tank.half_xy)
    longest = math.hypot(2 * hx, 2 * hy)
    hmax = min(HORIZONTAL_DISTANCE_M[1], longest * 0.9)
    for _ in range(200):
        h = _u(rng, HORIZONTAL_DISTANCE_M[0], hmax)
        ang = _u(rng, -math.pi, math.pi)
        v = h * np.array([math.cos(ang), math.sin(ang)])
        # the air point uniform over where it can be with the water point v away, inside
        lo = np.array([-hx, -hy]) + np.maximum(0.0, -v)
        hi = np.array([hx, hy]) - np.maximum(0.0, v)
        if np.any(lo > hi):
            continue
        a = np.array([_u(rng, lo[0], hi[0]), _u(rng, lo[1], hi[1])])
        w = a + v
        return ((float(a[0]), float(a[1]), _air_z(rng, tank)), (float(w[0]), float(w[1]), _water_z(rng, tank)))
    # a small tank: corner to corner
    return ((-hx, -hy, _air_z(rng, tank)), (hx, hy, _water_z(rng, tank)))


def _draw_tasks(rng: np.random.Generator, tank: Tank) -> dict[str, Task]:
    if tank == PAPER_TANK and rng.random() < 0.5:
        return dict(PAPER_TASKS)
    air, water = _draw_pair(rng, tank)
    aw = Task(start=air, target=water)
    if rng.random() < 0.5:
        wa = Task(start=water, target=air)  # the paper's way: the same points, reversed
    else:
        air2, water2 = _draw_pair(rng, tank)
        wa = Task(start=water2, target=air2)
    return {"air-water": aw, "water-air": wa}


def _box_across(p_xy, heading: float, length: float, thick: float, z0: float, z1: float,
                offset: float = 0.0, yaw_jitter_deg: float = 0.0) -> Box:
    """A wall whose length runs across `heading` (the line's), centred `offset` m to one side."""
    perp = np.array([-math.sin(heading), math.cos(heading)])
    c = np.asarray(p_xy, float) + offset * perp
    yaw = math.degrees(heading) + 90.0 + yaw_jitter_deg
    return Box(center=(float(c[0]), float(c[1]), (z0 + z1) / 2), size=(length, thick, z1 - z0),
               yaw_deg=round(yaw % 360.0, 3))


def _wall_from(anchor_xy, direction: float, length: float, thick: float, z0: float, z1: float) -> Box:
    """A wall that starts at `anchor_xy` and runs `length` m along `direction` (rad)."""
    u = np.array([math.cos(direction), math.sin(direction)])
    c = np.asarray(anchor_xy, float) + u * length / 2
    return Box(center=(float(c[0]), float(c[1]), (z0 + z1) / 2), size=(length, thick, z1 - z0),
               yaw_deg=round(math.degrees(direction) % 360.0, 3))


def _fit(box: Box, tank: Tank, anchor_xy=None) -> Box:
    """The box shortened (by 20 % steps, at most 6) until its corners are inside the tank; about
    its centre, or keeping the end at `anchor_xy`."""
    for _ in range(6):
        if _inside_tank(box, tank):
            return box
        length = box.size[0] * 0.8
        if anchor_xy is None:
            box = Box(box.center, (length, *box.size[1:]), box.yaw_deg)
        else:
            box = _wall_from(anchor_xy, math.radians(box.yaw_deg), length, box.size[1],
                             box.center[2] - box.size[2] / 2, box.center[2] + box.size[2] / 2)
    return box


def _feature(kind: str, rng: np.random.Generator, tank: Tank, p: np.ndarray, heading: float,
             across: bool) -> list[Obstacle]:
    """The primitives of one feature at point p (on the line when `across`), the line's heading."""
    fl, top, wz = tank.floor_z, tank.top_z, tank.water_z
    jit = _u(rng, -25.0, 25.0)
    lateral = (lambda length: _u(rng, -0.35, 0.35) * length) if across else (lambda length: 0.0)
    if kind == "wall":
        length = _u(rng, 2.0, 8.0)
        return [_fit(_box_across(p[:2], heading, length, _u(rng, 0.15, 0.4), fl, top, lateral(length), jit), tank)]
    if kind == "half_wall":
        length = _u(rng, 2.0, 7.0)
        pz = max(float(p[2]), wz + 0.8)
        if rng.random() < 0.5:  # a band in air (env2's)
            z0 = max(wz + 0.2, pz - _u(rng, 0.6, 1.5))
            z1 = min(top - 0.3, pz + _u(rng, 0.6, 1.5))
        else:  # a quay wall: floor to a top in air, room above it
            z0, z1 = fl, min(top - 1.4, pz + _u(rng, 0.4, 1.2))
        if z1 - z0 < 0.5:
            return []
        return [_fit(_box_across(p[:2], heading, length, _u(rng, 0.15, 0.4), z0, z1, lateral(length), jit), tank)]
    if kind == "underwater_wall":
        length = _u(rng, 2.0, 8.0)
        pz = min(float(p[2]), wz - 0.5)
        z1 = min(wz + 0.3, max(pz + _u(rng, 0.4, 1.0), wz - _u(rng, 0.2, 0.6)))
        return [_fit(_box_across(p[:2], heading, length, _u(rng, 0.15, 0.4), fl, z1, lateral(length), jit), tank)]
    if kind == "narrow_gap":
        gap = _u(rng, *GAP_WIDTH_M)
        off = _u(rng, -0.8, 0.8) if across else 0.0
        thick = _u(rng, 0.15, 0.35)
        across_dir = heading + math.pi / 2 + math.radians(jit * 0.2)
        u = np.array([math.cos(across_dir), math.sin(across_dir)])
        mid = p[:2] + off * np.array([-math.sin(heading), math.cos(heading)])
        out = []
        for side in (-1.0, 1.0):
            anchor = mid + side * (gap / 2) * u
            d = across_dir if side > 0 else across_dir + math.pi
            out.append(_fit(_wall_from(anchor, d, _u(rng, 2.0, 6.0), thick, fl, top), tank, anchor))
        return out
    if kind == "pile_field":
        r = _u(rng, 0.1, 0.3)
        spacing = 2 * r + PILE_EDGE_GAP_M + _u(rng, 0.0, 0.9)
        rows, cols = int(rng.integers(2, 5)), int(rng.integers(2, 6))
        z1 = top if rng.random() < 0.7 else min(top, wz + _u(rng, 0.5, 2.0))  # under a deck: ends in air
        fwd, perp = np.array([math.cos(heading), math.sin(heading)]), np.array([-math.sin(heading), math.cos(heading)])
        c0 = p[:2] + (_u(rng, -0.5, 0.5) * spacing) * perp
        out = []
        for i in range(rows):
            for j in range(cols):
                q = (c0 + (i - (rows - 1) / 2) * spacing * fwd + (j - (cols - 1) / 2) * spacing * perp
                     + rng.uniform(-0.15, 0.15, 2))
                out.append(Cylinder(center=(float(q[0]), float(q[1])), radius=r, z=(fl, z1)))
        return out
    if kind in ("pipe_air", "pipe_water"):
        if kind == "pipe_air":
            zc = float(p[2]) if across else _u(rng, wz + 0.5, top - 0.5)
            zc = float(np.clip(zc, wz + 0.4, top - 0.4))
        else:
            zc = float(p[2]) if across else _u(rng, fl + 0.3, wz - 0.3)
            zc = float(np.clip(zc, fl + 0.3, wz - 0.3))
        n = 1 if rng.random() < 0.6 else int(rng.integers(2, 4))  # a rack: stacked pipes
        pitch = _u(rng, 0.45, 0.8)
        r = _u(rng, 0.08, 0.3)
        half = _u(rng, 2.0, 6.0)
        a = heading + math.pi / 2 + math.radians(jit)
        d = np.array([math.cos(a), math.sin(a)]) * half
        out = []
        for k in range(n):
            z = zc + (k - (n - 1) / 2) * pitch
            if not (fl + r < z < top - r):
                continue
            s, e = _clip_segment(p[:2] - d, p[:2] + d, tank)
            out.append(Pipe(start=(float(s[0]), float(s[1]), z), end=(float(e[0]), float(e[1]), z), radius=r))
        return out
    if kind == "floating":
        which = rng.random()
        if which < 0.5:  # a pontoon
            z0, z1 = wz - _u(rng, 0.2, 0.6), wz + _u(rng, 0.2, 0.5)
            return [_box_across(p[:2], heading, _u(rng, 1.5, 4.0), _u(rng, 1.0, 3.0), z0, z1,
                                lateral(2.0), jit)]
        if which < 0.8:  # a buoy
            return [Cylinder(center=(float(p[0]), float(p[1])), radius=_u(rng, 0.3, 0.8),
                             z=(wz - _u(rng, 0.3, 0.7), wz + _u(rng, 0.3, 0.6)))]
        r = _u(rng, 0.12, 0.3)  # a boom floating at the surface
        half = _u(rng, 2.0, 6.0)
        a = heading + math.pi / 2 + math.radians(jit)
        d = np.array([math.cos(a), math.sin(a)]) * half
        s, e = _clip_segment(p[:2] - d, p[:2] + d, tank)
        return [Pipe(start=(float(s[0]), float(s[1]), wz), end=(float(e[0]), float(e[1]), wz), radius=r)]
    if kind == "riser":
        return [Cylinder(center=(float(p[0]), float(p[1])), radius=_u(rng, 0.15, 0.7), z=(fl, top))]
    raise ValueError(kind)


def _clip_segment(s: np.ndarray, e: np.ndarray, tank: Tank) -> tuple[np.ndarray, np.ndarray]:
    """The part of the segment s -> e inside the tank's walls (by the parameter, not per axis)."""
    hx, hy = tank.half_xy
    lo, hi = 0.0, 1.0
    d = e - s
    for i, h in ((0, hx - 0.01), (1, hy - 0.01)):
        if abs(d[i]) < 1e-12:
            continue
        t0, t1 = sorted(((-h - s[i]) / d[i], (h - s[i]) / d[i]))
        lo, hi = max(lo, t0), min(hi, t1)
    if hi <= lo:
        return s, s
    return s + lo * d, s + hi * d


_ACROSS_AIR = {"wall": 0.30, "half_wall": 0.25, "narrow_gap": 0.15, "pile_field": 0.15, "pipe_air": 0.15}
_ACROSS_WATER = {"wall": 0.25, "underwater_wall": 0.30, "narrow_gap": 0.10, "pile_field": 0.15, "pipe_water": 0.20}
_CLUTTER = {"riser": 0.2, "pipe_air": 0.15, "pipe_water": 0.15, "floating": 0.15, "wall": 0.1,
            "underwater_wall": 0.1, "pile_field": 0.1, "half_wall": 0.05}


def _pick(rng: np.random.Generator, weights: dict[str, float]) -> str:
    names = list(weights)
    w = np.array([weights[n] for n in names])
    return names[int(rng.choice(len(names), p=w / w.sum()))]


def _valid_primitive(ob: Obstacle, tank: Tank, endpoints: list[np.ndarray],
                     clearance_m: float = ENDPOINT_CLEARANCE_M) -> bool:
    if isinstance(ob, Pipe) and np.allclose(ob.start, ob.end):
        return False
    if isinstance(ob, Box) and min(ob.size) <= 0:
        return False
    if not _inside_tank(ob, tank):
        return False
    return all(ob.signed_distance(q) >= clearance_m for q in endpoints)


def _beside(rng: np.random.Generator, tank: Tank, p: np.ndarray) -> tuple[str, list[Obstacle]]:
    """One structure whose nearest surface is BESIDE_CLEARANCE_M from endpoint p, in p's medium:
    under water a pipe (beside, above or below p), a riser or an underwater wall; in air a riser,
    a pipe or a wall. (kind, primitives)."""
    fl, top, wz = tank.floor_z, tank.top_z, tank.water_z
    d = _u(rng, *BESIDE_CLEARANCE_M)
    bearing = _u(rng, -math.pi, math.pi)
    n_h = np.array([math.cos(bearing), math.sin(bearing)])  # from p toward the structure
    under = p[2] < wz
    kind = _pick(rng, {"pipe": 0.6, "riser": 0.2, "wall": 0.2} if under else {"riser": 0.35, "pipe": 0.4, "wall": 0.25})
    if kind == "riser":
        r = _u(rng, 0.15, 0.5)
        c = p[:2] + (d + r) * n_h
        return "riser", [Cylinder(center=(float(c[0]), float(c[1])), radius=r, z=(fl, top))]
    if kind == "wall":
        thick, length = _u(rng, 0.15, 0.35), _u(rng, 1.5, 5.0)
        c = p[:2] + (d + thick / 2) * n_h
        z1 = min(top, wz + _u(rng, 0.2, 0.6)) if under else top  # a quay wall under water
        wall = Box(center=(float(c[0]), float(c[1]), (fl + z1) / 2), size=(length, thick, z1 - fl),
                   yaw_deg=round((math.degrees(bearing) + 90.0) % 360.0, 3))
        return ("underwater_wall" if under else "wall"), [_fit(wall, tank)]
    # a pipe whose axis passes p at d + r, the offset anywhere from straight below to straight
    # above it, across the pipe's run
    r = _u(rng, 0.08, 0.3)
    lo, hi = ((fl + r, wz - r) if under else (wz + r, top - r))  # the axis stays in p's medium
    dz_lo, dz_hi = max(lo - p[2], -(d + r)), min(hi - p[2], d + r)
    if dz_lo >= dz_hi:
        return "pipe_water" if under else "pipe_air", []
    dz = _u(rng, dz_lo, dz_hi)
    axis = p + np.array([*(math.sqrt((d + r) ** 2 - dz ** 2) * n_h), dz])
    run = np.array([-n_h[1], n_h[0]]) * _u(rng, 1.0, 4.0)  # half its length
    a, b = _clip_segment(axis[:2] - run, axis[:2] + run, tank)
    z = float(axis[2])
    return ("pipe_water" if under else "pipe_air"), [
        Pipe(start=(float(a[0]), float(a[1]), z), end=(float(b[0]), float(b[1]), z), radius=r)]


def _sensors_clear(ob: Obstacle, p: np.ndarray, tank: Tank) -> bool:
    """Whether the range sensor of p's medium (the sonar under water, the LIDAR in air) keeps
    BESIDE_SENSOR_M from `ob` at 16 yaws about endpoint p."""
    site = sensor_sites_body_m()["sonar" if p[2] < tank.water_z else "lidar"]
    for yaw in np.linspace(0.0, 2 * math.pi, 16, endpoint=False):
        c, s = math.cos(yaw), math.sin(yaw)
        q = p + np.array([c * site[0] - s * site[1], s * site[0] + c * site[1], site[2]])
        if ob.signed_distance(q) < BESIDE_SENSOR_M:
            return False
    return True


def check_beside_fraction(beside_fraction: float) -> None:
    """ValueError unless beside_fraction (a chance per endpoint) is in [0, 1]."""
    if not 0.0 <= beside_fraction <= 1.0:
        raise ValueError(f"beside_fraction must be in [0, 1], got {beside_fraction}")


def generate(seed: int, beside_fraction: float = 0.0) -> Generated:
    """A random scenario and the features placed in it; the same seed gives the same scenario.

    beside_fraction > 0 (training only): after the features, each distinct start or target gets,
    with this probability, a structure BESIDE_CLEARANCE_M from it (role "beside"), drawn from a
    second RNG stream so that every other obstacle is the one of `generate(seed)`."""
    check_beside_fraction(beside_fraction)
    rng = np.random.default_rng(seed)
    tank = _draw_tank(rng)
    tasks = _draw_tasks(rng, tank)
    endpoints = [np.asarray(p, float) for t in tasks.values() for p in (t.start, t.target)]
    space = _FreeSpace(tank)
    obstacles: list[Obstacle] = []
    features: list[Feature] = []

    def place(kind: str, role: str, p: np.ndarray, heading: float, across: bool, keep_partial: bool) -> bool:
        prims = _feature(kind, rng, tank, p, heading, across)
        ok = [o for o in prims if _valid_primitive(o, tank, endpoints)]
        if not ok or (not keep_partial and len(ok) < len(prims)) or (kind == "pile_field" and len(ok) < 3):
            return False
        return add(kind, role, ok)

    def add(kind: str, role: str, ok: list[Obstacle], gap_m: float = STRUCTURE_GAP_M) -> bool:
        # separate structures do not touch or cross: a gap between two is one a vehicle passes
        if obstacles and np.any(space.occupied(ok, gap_m) & space.occupied(obstacles, VOXEL_M / 2)):
            return False
        if not space.connected(space.with_obstacles(obstacles + ok), tasks):
            return False
        obstacles.extend(ok)
        features.append(Feature(kind, role, len(ok)))
        return True

    # across each task's straight line: 0 (10 %), 1 (50 %) or 2 (40 %) features, plus a
    # floating structure where the line crosses the surface (30 %)
    for tname in TASKS:
        t = tasks[tname]
        s, e = np.asarray(t.start), np.asarray(t.target)
        heading = math.atan2(e[1] - s[1], e[0] - s[0])
        n_across = int(rng.choice(3, p=[0.10, 0.50, 0.40]))
        for _ in range(n_across):
            for _try in range(30):
                f = _u(rng, 0.2, 0.8)
                p = s + f * (e - s)
                kind = _pick(rng, _ACROSS_AIR if p[2] >= tank.water_z else _ACROSS_WATER)
                if place(kind, f"across:{tname}", p, heading, True, kind == "pile_field"):
                    break
        if rng.random() < 0.3:
            f0 = (s[2] - tank.water_z) / (s[2] - e[2])  # where the line meets the surface
            for _try in range(8):
                p = s + float(np.clip(f0 + _u(rng, -0.1, 0.1), 0.05, 0.95)) * (e - s)
                if place("floating", f"across:{tname}", p, heading, True, False):
                    break

    # clutter anywhere, more in a larger tank; at least 4 features in all
    area = tank.size_xy[0] * tank.size_xy[1]
    n_clutter = max(int(rng.integers(1, min(7, 2 + int(area // 50)))), 4 - len(features))
    hx, hy = tank.half_xy
    placed = 0
    for _try in range(12 * n_clutter + 100):
        if placed >= n_clutter and len(obstacles) >= 4:
            break
        kind = _pick(rng, _CLUTTER)
        p = np.array([_u(rng, -hx + 0.5, hx - 0.5), _u(rng, -hy + 0.5, hy - 0.5), 0.0])
        placed += place(kind, "clutter", p, _u(rng, -math.pi, math.pi), False, kind == "pile_field")

    if beside_fraction > 0.0:
        brng = np.random.default_rng((seed, BESIDE_STREAM))
        distinct = list({tuple(q): q for q in endpoints}.values())
        for q in distinct:
            if brng.random() >= beside_fraction:
                continue
            for _try in range(20):
                kind, prims = _beside(brng, tank, q)
                near = min((o.signed_distance(q) for o in prims), default=math.inf)
                if (prims and near < ENDPOINT_CLEARANCE_M
                        and all(_valid_primitive(o, tank, distinct, BESIDE_CLEARANCE_M[0])
                                and all(_sensors_clear(o, e, tank) for e in distinct) for o in prims)
                        and add(kind, "beside", prims, BESIDE_GAP_M)):
                    break

    tag = f" beside={beside_fraction:g}" if beside_fraction > 0.0 else ""
    scen = Scenario(
        name=f"proc{seed}",
        tank=tank,
        obstacles=tuple(obstacles),
        tasks=tasks,
        goal_min=(-hx + 1.0, -hy + 1.0, tank.floor_z + 0.4),
        goal_max=(hx - 1.0, hy - 1.0, tank.top_z - 1.0),
        source=f"<generated seed={seed}{tag}>",
    )
    # Through the file validator, so generated and hand-written scenarios obey one schema.
    parsed = parse_scenario(tomllib.loads(scenario_to_toml(scen)), source=scen.source)
    return Generated(scenario=parsed, features=tuple(features), seed=seed)


def generate_scenario(seed: int, beside_fraction: float = 0.0) -> Scenario:
    """A random scenario; the same seed (and beside_fraction) gives the same scenario."""
    return generate(seed, beside_fraction).scenario


def reachable(scn: Scenario) -> bool:
    """Whether every task's start connects to its target through free voxels (the generator's
    test, on the scenario as parsed back from its TOML)."""
    space = _FreeSpace(scn.tank)
    return space.connected(space.with_obstacles(list(scn.obstacles)), scn.tasks)
