"""A training-only demonstrator that knows the map: the scenario's geometry and the vehicle's true
pose (learning by cheating, Chen et al. 2019). It never flies the vehicle: the students it
teaches read the 26-d observation only, as every policy does (docs/agents.md, "A teacher that
knows the map").

Why: every BBA teacher reads the same ranges its students read, so a copy is at best as good as
it, and the best of them flies 86.7 % of the test suite (docs/navigation.md). Its misses are
limits of what a planar ring shows: structure tops between the hull and the ring, dead ends it
turns back from, gaps it cannot judge. A teacher that plans over the map has none of these.

How: a 3-D grid of the tank (0.25 m voxels). Each voxel's clearance is its centre's distance
to the nearest obstacle or tank face; voxels with less than `min_clearance_m` are closed. The
cost of a metre through a voxel grows as its clearance falls below `wide_clearance_m`, and is
`water_cost` times higher under water (the sonar sees 90 deg against the LIDAR's 270: a student
sees less there). Dijkstra from the target gives every open voxel its cost-to-go; the teacher
looks `lookahead_m` down that field and steers for that point.

Two teachers (MAP_TEACHERS): `map` takes the cheapest way, gliding down from the start; its
students copied its speed and met what their ranges do not show (tops below the ring, the water
ahead of the sonar). `map-level` keeps the map's way round and flies a profile its students can
see: level (climbing a little) until near the target, then down through the water over it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from controllers.rotation import wrap_pi
from huauv_stack.companion import observation as ob
from sim.generator import signed_distances_m  # the scenario's own obstacle shapes
from sim.scenario import Scenario


@dataclass(frozen=True)
class MapTeacherParams:
    voxel_m: float = 0.25
    min_clearance_m: float = 0.65  # closed below: the collision range is 0.5 m
    wide_clearance_m: float = 1.1  # no extra cost above this clearance
    near_cost: float = 4.0  # extra cost per metre at min_clearance_m (linear to 0 at wide_clearance_m)
    water_cost: float = 4.0  # cost factor of a metre under water
    # under water, no turn where the clearance is below this: the sonar's 90 deg cone swept
    # in place reads whatever stands beside the vehicle (a range under 0.5 m ends the task)
    water_turn_clearance_m: float = 1.0
    lookahead_m: float = 1.0
    align_full_deg: float = 25.0  # full forward speed within this heading error
    align_zero_deg: float = 60.0  # none beyond this
    yaw_gain: float = 1.0
    approach_gain_ps: float = 0.8  # speed at most this x the distance left, per axis (1/s)
    vertical_only_ratio: float = 0.35  # below this horizontal share of the aim, no forward or turn
    # how the lookahead walks down the field: "greedy" (the neighbour with the least cost-to-go,
    # the map teacher of session 23's first runs) or "bellman" (least move cost + cost-to-go:
    # needed where moves cost more one way than the other, as descent_cost makes them)
    lookahead_rule: str = "greedy"
    # what its students can see (map-level): a ring of ranges in the horizontal plane shows what
    # is ahead, not what is below. Farther than descent_radius_m from the target (horizontally),
    # a move down costs descent_cost times as much; with water_horizontal_only, water_cost is paid
    # only by moves with a horizontal part (the sonar sees ahead, the target's column is clear);
    # in air, on a level aim beyond descent_radius_m, climb air_climb_slope m per metre forward
    # while less than air_climb_cap_m above the target (bba-glide-climb's rule, so that the ring
    # sees the tops ahead: docs/navigation.md)
    descent_radius_m: float = math.inf
    descent_cost: float = 1.0
    water_horizontal_only: bool = False
    air_climb_slope: float = 0.0
    air_climb_cap_m: float = math.inf


@dataclass(frozen=True)
class TeacherPose:
    """What the map teacher reads beyond the observation: true pose, target and scenario."""

    scenario: Scenario
    position_m: tuple[float, float, float]  # world ENU
    yaw_rad: float  # world, from +x, counter-clockwise
    target_m: tuple[float, float, float]
    range_sensor: str  # "lidar" or "sonar": the rotated views of the relabelled copies need it


class _Grid:
    """Voxel centres of a tank, each one's clearance (m) to the obstacles and the tank, and what
    the teacher's params make of it: open or closed, and the near-face cost factor."""

    def __init__(self, scn: Scenario, p: MapTeacherParams) -> None:
        t, voxel_m = scn.tank, p.voxel_m
        hx, hy = t.half_xy
        self.voxel_m = voxel_m
        self.lo = np.array([-hx, -hy, t.floor_z])
        self.axes = [np.arange(-hx + voxel_m / 2, hx, voxel_m), np.arange(-hy + voxel_m / 2, hy, voxel_m),
                     np.arange(t.floor_z + voxel_m / 2, t.top_z, voxel_m)]
        self.shape = tuple(len(a) for a in self.axes)
        g = np.stack(np.meshgrid(*self.axes, indexing="ij"), axis=-1).reshape(-1, 3)
        clr = np.minimum.reduce([hx - np.abs(g[:, 0]), hy - np.abs(g[:, 1]), g[:, 2] - t.floor_z, t.top_z - g[:, 2]])
        for obstacle in scn.obstacles:
            clr = np.minimum(clr, signed_distances_m(obstacle, g))
        self.centres = g
        self.clearance = clr
        self.water = g[:, 2] < t.water_z
        self.open = clr >= p.min_clearance_m
        span = max(p.wide_clearance_m - p.min_clearance_m, 1e-6)
        self.near = 1.0 + p.near_cost * np.clip((p.wide_clearance_m - clr) / span, 0.0, 1.0)

    def index(self, p) -> tuple[int, int, int]:
        ijk = np.floor((np.asarray(p, float) - self.lo) / self.voxel_m).astype(int)
        return tuple(int(np.clip(ijk[i], 0, self.shape[i] - 1)) for i in range(3))

    def flat(self, ijk) -> int:
        return int(np.ravel_multi_index(ijk, self.shape))


_OFFSETS = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)])


class _Field:
    """Cost-to-go to one target over the open voxels of a grid (inf where closed or cut off)."""

    def __init__(self, grid: _Grid, target_m, p: MapTeacherParams) -> None:
        self.grid = grid
        self.p = p
        n = len(grid.clearance)
        tgt = np.asarray(target_m, float)
        self.far = np.hypot(grid.centres[:, 0] - tgt[0], grid.centres[:, 1] - tgt[1]) > p.descent_radius_m
        idx = np.arange(n).reshape(grid.shape)
        rows, cols, w = [], [], []
        for off in _OFFSETS:
            src = idx[tuple(slice(max(0, -o), grid.shape[a] - max(0, o)) for a, o in enumerate(off))].ravel()
            dst = idx[tuple(slice(max(0, o), grid.shape[a] - max(0, -o)) for a, o in enumerate(off))].ravel()
            keep = grid.open[src] & grid.open[dst]
            src, dst = src[keep], dst[keep]
            # Dijkstra runs from the target, so each move src -> dst is the edge dst -> src
            rows.append(dst)
            cols.append(src)
            w.append(self.move_costs(src, dst, off[None, :]))
        # a virtual node n: the target, joined to every open voxel within 0.45 m of it (the
        # arrival sphere is 0.5 m), so that a target nearer a structure than min_clearance_m is
        # still reached
        d = np.linalg.norm(grid.centres - tgt, axis=1)
        near = np.flatnonzero(grid.open & (d < 0.45))
        if near.size == 0:
            near = np.flatnonzero(grid.open & (d < 0.45 + 2 * grid.voxel_m))
        rows.append(np.full(near.size, n))
        cols.append(near)
        w.append(d[near] + 1e-6)
        graph = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(n + 1, n + 1))
        self.togo = dijkstra(graph.tocsr(), directed=True, indices=n)[:n]

    def move_costs(self, src: np.ndarray, dst: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        """The cost of each move src -> dst (flat indices) by its voxel offset (rows of `offsets`,
        or one row for all): its length times the mean of both ends' near-face and water factors
        (water for moves with a horizontal part only, with water_horizontal_only), times
        descent_cost for a move down from farther than descent_radius_m."""
        g, p = self.grid, self.p
        wet = (offsets[:, 0] != 0) | (offsets[:, 1] != 0) | (not p.water_horizontal_only)
        f_src = g.near[src] * np.where(g.water[src] & wet, p.water_cost, 1.0)
        f_dst = g.near[dst] * np.where(g.water[dst] & wet, p.water_cost, 1.0)
        cost = 0.5 * (f_src + f_dst) * g.voxel_m * np.linalg.norm(offsets, axis=1)
        return np.where((offsets[:, 2] < 0) & self.far[src], cost * p.descent_cost, cost)

    def descend(self, flat: int, steps: int) -> int:
        """The voxel `steps` moves down the cost-to-go from `flat`, each move the one that the
        field's own Bellman equation takes (least move cost + cost-to-go after it; "greedy":
        the neighbour of least cost-to-go); it stops where no move lowers the cost-to-go
        (beside the target)."""
        g = self.grid
        shape = np.array(g.shape)
        here = flat
        for _ in range(steps):
            nb = np.array(np.unravel_index(here, g.shape)) + _OFFSETS
            ok = np.all((nb >= 0) & (nb < shape), axis=1)
            flats = np.ravel_multi_index(tuple(nb[ok].T), g.shape)
            if self.p.lookahead_rule == "bellman":
                cost = self.move_costs(np.full(flats.shape, here), flats, _OFFSETS[ok])
                totals = np.where(g.open[flats], self.togo[flats] + cost, np.inf)
            else:
                totals = self.togo[flats]
            best = int(np.argmin(totals))
            v = int(flats[best])
            if not np.isfinite(totals[best]) or not self.togo[v] < self.togo[here]:
                break
            here = v
        return int(here)


class MapTeacher:
    """`act(obs, pose)` returns policy units in [-1, 1], as a BBA's `act` does."""

    name = "map"

    def __init__(self, params: MapTeacherParams = MapTeacherParams(), cached: int = 16) -> None:
        if params.lookahead_rule not in ("greedy", "bellman"):
            raise ValueError(f"lookahead_rule must be 'greedy' or 'bellman', got {params.lookahead_rule!r}")
        self.p = params
        # the last `cached` grids and fields (a training run draws among 201 scenarios; a big
        # tank's grid is about 200k voxels)
        self._grids: dict[int, _Grid] = {}
        self._fields: dict[tuple, _Field] = {}
        self._cached = cached

    def reset(self) -> None:  # memoryless: the field is a function of the map and target
        pass

    def _field(self, scn: Scenario, target_m) -> _Field:
        key = (id(scn), tuple(round(float(v), 4) for v in target_m))
        f = self._fields.pop(key, None)
        if f is None:
            grid = self._grids.pop(id(scn), None) or _Grid(scn, self.p)
            self._grids[id(scn)] = grid
            if len(self._grids) > self._cached:
                self._grids.pop(next(iter(self._grids)))
            f = _Field(grid, target_m, self.p)
        self._fields[key] = f  # most recent last
        if len(self._fields) > self._cached:
            self._fields.pop(next(iter(self._fields)))
        return f

    def _aim_m(self, field: _Field, pos: np.ndarray, tgt: np.ndarray, here: int) -> np.ndarray:
        """The point the teacher steers for (world m) from voxel `here` at pos."""
        p, g = self.p, field.grid
        if not np.isfinite(field.togo[here]):
            # in a closed voxel (nearer a structure than min_clearance_m): the open voxel with a
            # way to the target within a metre, straight above or below where there is one (a
            # vertical move needs no turn), else the nearest
            d = np.linalg.norm(g.centres - pos, axis=1)
            cand = np.flatnonzero(np.isfinite(field.togo) & (d < 1.0))
            if cand.size == 0:
                return tgt
            column = cand[np.hypot(*(g.centres[cand, :2] - pos[:2]).T) < g.voxel_m]
            if column.size:
                return g.centres[int(column[np.argmin(field.togo[column])])]
            return g.centres[int(cand[np.argmin(d[cand])])]
        steps = max(1, int(round(p.lookahead_m / g.voxel_m)))
        ahead = field.descend(here, steps)
        aim = g.centres[ahead]
        if float(np.linalg.norm(tgt - pos)) < p.lookahead_m or float(np.linalg.norm(aim - tgt)) < g.voxel_m:
            aim = tgt
        return aim

    def act(self, obs: np.ndarray, pose: TeacherPose) -> np.ndarray:
        p = self.p
        pos, tgt = np.asarray(pose.position_m, float), np.asarray(pose.target_m, float)
        field = self._field(pose.scenario, tgt)
        here = field.grid.flat(field.grid.index(pos))
        d = self._aim_m(field, pos, tgt, here) - pos
        horiz = float(math.hypot(d[0], d[1]))
        dist = float(np.linalg.norm(d))
        tgt_left = tgt - pos
        vmax, fmax = ob.MAX_VERTICAL_MPS, ob.MAX_FORWARD_MPS
        if dist < 1e-6:
            hold = ob.VelocityCommand(forward_mps=0.0, vertical_mps=0.0, yaw_change_rad=0.0)
            return ob.unscale_command(hold).astype(np.float32)
        if horiz < p.vertical_only_ratio * dist:
            # a vertical move: no turn, which would sweep the ranges for nothing
            vertical = float(np.clip(p.approach_gain_ps * d[2] * 2.0, -vmax, vmax))
            cmd = ob.VelocityCommand(forward_mps=0.0, vertical_mps=vertical, yaw_change_rad=0.0)
            return ob.unscale_command(cmd).astype(np.float32)
        err = wrap_pi(math.atan2(d[1], d[0]) - pose.yaw_rad)
        yaw = float(np.clip(p.yaw_gain * err, -ob.MAX_YAW_STEP_RAD, ob.MAX_YAW_STEP_RAD))
        if pos[2] < pose.scenario.tank.water_z and field.grid.clearance[here] < p.water_turn_clearance_m:
            yaw = 0.0
        full, zero = math.radians(p.align_full_deg), math.radians(p.align_zero_deg)
        align = float(np.clip((zero - abs(err)) / (zero - full), 0.0, 1.0))
        # the fastest speed along the aim that keeps both axes within their limits
        scale = min(fmax / horiz, vmax / abs(d[2])) if abs(d[2]) > 1e-9 else fmax / horiz
        forward = min(scale * horiz * align, p.approach_gain_ps * float(math.hypot(tgt_left[0], tgt_left[1])) + 0.02)
        vertical = float(np.clip(scale * d[2], -vmax, vmax))
        if abs(tgt_left[2]) < 1.0:
            vertical = float(np.clip(vertical, -p.approach_gain_ps * abs(tgt_left[2]) - 0.02,
                                     p.approach_gain_ps * abs(tgt_left[2]) + 0.02))
        level = abs(d[2]) < 0.1 * horiz
        far = float(math.hypot(tgt_left[0], tgt_left[1])) > p.descent_radius_m
        if p.air_climb_slope > 0.0 and level and far and pos[2] >= pose.scenario.tank.water_z \
                and -tgt_left[2] < p.air_climb_cap_m:
            vertical = p.air_climb_slope * forward
        cmd = ob.VelocityCommand(forward_mps=float(forward), vertical_mps=vertical, yaw_change_rad=yaw)
        return ob.unscale_command(cmd).astype(np.float32)


# The map teachers a demonstrator name can give (imitation.DEMONSTRATORS).
MAP_TEACHERS: dict[str, MapTeacherParams] = {
    # session 23's first: the cheapest path at 0.65-1.1 m off every face, water 4 times dearer
    "map": MapTeacherParams(),
    # what its students can see: bba-glide-late's profile (no descent until within 2 m of the
    # target, straight down through the water, bba-glide-climb's climb on the level air leg)
    # with the map's way round, 0.7-1.4 m off every face
    "map-level": MapTeacherParams(min_clearance_m=0.7, wide_clearance_m=1.4, lookahead_rule="bellman",
                                  descent_radius_m=2.0, descent_cost=8.0, water_horizontal_only=True,
                                  air_climb_slope=0.2, air_climb_cap_m=3.5),
}


def teacher_pose(env, info: dict) -> TeacherPose:
    """The map teacher's input at this step of a huauv/Nav-v0 env (true pose, from the sim)."""
    from controllers.rotation import yaw_of_quat

    u = env.unwrapped
    pos = info["position_m"]
    return TeacherPose(u.scenario, (float(pos[0]), float(pos[1]), float(pos[2])),
                       float(yaw_of_quat(u.sim.d.qpos[3:7])), tuple(float(v) for v in info["target_m"]),
                       info["range_sensor"])
