"""Where a mission's time goes: a lower bound on the mission time of a scenario's task, and each
policy's flights measured against it (issue 16's env1 air-water target of 19.3 s).

    .venv/bin/python benchmarks/mission_time_budget.py [--scenario env1] [--task air-water]
        [--policies bundled:td3-lstm,bundled:sac-lstm,bba-glide-late] [--trials 10] [--workers 1]

The bound: no vehicle that obeys the navigation limits (docs/design.md: forward at most
MAX_FORWARD_MPS, vertical at most MAX_VERTICAL_MPS, the two independent) finishes faster than
the shortest horizontal path that keeps every range return >= COLLISION_RANGE_M, flown at full
forward speed, ending anywhere within ARRIVAL_M of the target in 3-D. The path is a shortest path
on a 16-connected grid of `--grid-m` cells, shortened by the most such a grid can stretch a
path (GRID_STRETCH, 2.7 %). Only obstacles that block every sampled height between
the start and the target count (the rest could be flown over or under), so it stays a lower
bound. No acceleration, no turns: the true optimum is above it.

Each flight (EKF in the loop, evaluation seed 0, the trials of `huauv eval`) is then split into:
- detour: (horizontal path flown - the bound's path) / MAX_FORWARD_MPS;
- slow flight: the rest of the time its horizontal path would take at full speed;
- stalled: the steps slower than 0.1 m/s horizontally before the last faster one (turns in
  place, stops beside an obstacle);
- the time of the first descent (the first step 0.1 m below the start);
- the vertical end: the time after the last step faster than 0.1 m/s horizontally (the BBAs
  close the last of a deep target straight down, `above_target_m`).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def free_grid(scenario, z_lo: float, z_hi: float, grid_m: float,
              margin_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(xs, ys, free[ix, iy]): a cell is blocked when every sampled height in [z_lo, z_hi] is
    within `margin_m` of an obstacle or the tank's side walls."""
    hx, hy = scenario.tank.half_xy
    xs = np.arange(-hx, hx + 1e-9, grid_m)
    ys = np.arange(-hy, hy + 1e-9, grid_m)
    zs = np.linspace(z_lo, z_hi, max(2, int(math.ceil((z_hi - z_lo) / 0.25)) + 1))
    free = np.zeros((len(xs), len(ys)), bool)
    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            # not Scenario.clearance: it also counts the floor and the top, which bound the
            # heights sampled, not the horizontal way
            walls = min(hx - abs(x), hy - abs(y))
            if walls < margin_m:
                continue
            for z in zs:
                p = np.array([x, y, z])
                if all(ob.signed_distance(p) >= margin_m for ob in scenario.obstacles):
                    free[i, j] = True
                    break
    return xs, ys, free


# the most a 16-connected grid path exceeds the segment it stands for: a direction halfway
# between two neighbouring grid directions, atan(1/2) = 26.6 deg apart
GRID_STRETCH = 1.0 / math.cos(math.atan(0.5) / 2.0)


def _shifted(a: np.ndarray, dx: int, dy: int) -> np.ndarray:
    """out[i, j] = a[i + dx, j + dy], False off the grid."""
    nx, ny = a.shape
    out = np.zeros_like(a)
    out[max(0, -dx): nx - max(0, dx), max(0, -dy): ny - max(0, dy)] = a[max(0, dx): nx - max(0, -dx),
                                                                       max(0, dy): ny - max(0, -dy)]
    return out


def path_lengths(free: np.ndarray, grid_m: float, start: tuple[int, int]) -> np.ndarray:
    """Shortest-path length (m) from `start` to every cell through free cells, on a 16-connected
    grid (its paths are at most GRID_STRETCH longer than the straight segments they stand for)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    nx, ny = free.shape
    flat = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, w = [], [], []
    for dx, dy in [(1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)]:
        ok = free & _shifted(free, dx, dy)
        if 2 in (abs(dx), abs(dy)):  # a knight's move also needs the two cells it passes between
            mx, my = (dx // 2 if abs(dx) == 2 else 0), (dy // 2 if abs(dy) == 2 else 0)
            ok &= _shifted(free, mx, my) & _shifted(free, dx - mx, dy - my)
        a = flat[ok]
        rows.append(a)
        cols.append(a + dx * ny + dy)
        w.append(np.full(a.size, grid_m * math.hypot(dx, dy)))
    r, c, d = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    g = coo_matrix((d, (r, c)), shape=(nx * ny, nx * ny)).tocsr()
    return dijkstra(g, indices=int(flat[start]), directed=False).reshape(nx, ny)


def time_bound(path_m: float, dz_m: float, v_h: float, v_v: float, arrival_m: float) -> tuple[float, float]:
    """(seconds, metres): the least max(horizontal time, vertical time) over the points of
    arrival (h, v) with h^2 + v^2 = arrival_m^2, h off the path's end, v off the height difference;
    and the horizontal path flown at that optimum."""
    best = (math.inf, 0.0)
    for a in np.linspace(0.0, math.pi / 2.0, 901):
        h, v = arrival_m * math.cos(a), arrival_m * math.sin(a)
        t = max(max(path_m - h, 0.0) / v_h, max(abs(dz_m) - v, 0.0) / v_v)
        best = min(best, (t, max(path_m - h, 0.0)))
    return best


def flight_split(traj_m: np.ndarray, path_bound_m: float, step_s: float, v_h: float) -> dict:
    step_m = np.hypot(np.diff(traj_m[:, 0]), np.diff(traj_m[:, 1]))
    horiz = float(np.sum(step_m))
    t = (len(traj_m) - 1) * step_s
    below = np.nonzero(traj_m[:, 2] < traj_m[0, 2] - 0.1)[0]
    moving = np.nonzero(step_m > 0.1 * step_s)[0]  # steps faster than 0.1 m/s horizontally
    end = moving[-1] + 1 if moving.size else 0
    return {"time_s": t, "horizontal_m": horiz, "detour_s": (horiz - path_bound_m) / v_h,
            "slow_s": t - horiz / v_h, "first_descent_s": float(below[0] * step_s) if below.size else math.nan,
            "stalled_s": float(np.sum(step_m[:end] <= 0.1 * step_s) * step_s),
            "vertical_end_s": t - end * step_s}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="env1")
    ap.add_argument("--task", default="air-water")
    ap.add_argument("--policies", default="bundled:td3-lstm,bundled:sac-lstm,bba-glide-late")
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--grid-m", type=float, default=0.05, help="cell size of the path grid (m)")
    args = ap.parse_args(argv)
    if args.trials < 1 or not args.grid_m > 0.0:
        ap.error("--trials must be >= 1 and --grid-m > 0")

    from huauv_stack.companion import observation as ob
    from huauv_stack.errors import UserError
    from huauv_stack.learn.evaluation import run_row
    from sim.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(args.scenario)
        task = scenario.task(args.task)
    except (ScenarioError, OSError) as err:
        ap.error(str(err))
    t0 = time.perf_counter()
    (x0, y0, z0), (x1, y1, z1) = task.start, task.target
    xs, ys, free = free_grid(scenario, min(z0, z1), max(z0, z1), args.grid_m, ob.COLLISION_RANGE_M)

    def cell(x: float, y: float) -> tuple[int, int]:
        return int(np.argmin(np.abs(xs - x))), int(np.argmin(np.abs(ys - y)))

    dist = path_lengths(free, args.grid_m, cell(x0, y0))
    grid_path_m = float(dist[cell(x1, y1)])
    path_m = grid_path_m / GRID_STRETCH  # so that the bound stays below the true shortest path
    straight_m = math.hypot(x1 - x0, y1 - y0)
    bound_s, flown_m = time_bound(path_m, z1 - z0, ob.MAX_FORWARD_MPS, ob.MAX_VERTICAL_MPS, ob.ARRIVAL_M)
    print(f"{args.scenario} {args.task}: straight line {straight_m:.2f} m horizontal, {abs(z1 - z0):.2f} m vertical")
    print(f"shortest horizontal path keeping ranges >= {ob.COLLISION_RANGE_M} m: {grid_path_m:.2f} m on the "
          f"grid ({args.grid_m} m cells, {time.perf_counter() - t0:.1f} s), at least {path_m:.2f} m")
    print(f"lower bound on the mission time at {ob.MAX_FORWARD_MPS} m/s forward, {ob.MAX_VERTICAL_MPS} m/s "
          f"vertical, arrival within {ob.ARRIVAL_M} m: {bound_s:.2f} s ({flown_m:.2f} m flown)")
    print()
    head = (f"{'policy':<24} {'ok':>5} {'time (s)':>9} {'over bound':>10} {'path (m)':>9} "
            f"{'detour (s)':>10} {'slow (s)':>9} {'stalled (s)':>11} {'descent at (s)':>14} {'vertical end (s)':>16}")
    print(head)
    print("-" * len(head))
    for spec in [p for p in args.policies.split(",") if p]:
        try:
            row, results = run_row(spec, args.scenario, args.task, trials=args.trials, seed=0,
                                   localization="ekf", workers=args.workers, progress=False)
        except UserError as err:
            ap.error(str(err))
        splits = [flight_split(r.trajectory_m, flown_m, ob.STEP_S, ob.MAX_FORWARD_MPS) for r in results if r.success]
        if not splits:
            print(f"{spec:<24} {0:>2}/{args.trials:<2} (no successful flight)")
            continue
        med = {k: float(np.median([s[k] for s in splits])) for k in splits[0]}
        print(f"{spec:<24} {len(splits):>2}/{args.trials:<2} {med['time_s']:>9.2f} "
              f"{med['time_s'] - bound_s:>10.2f} {med['horizontal_m']:>9.2f} {med['detour_s']:>10.2f} "
              f"{med['slow_s']:>9.2f} {med['stalled_s']:>11.2f} {med['first_descent_s']:>14.2f} "
              f"{med['vertical_end_s']:>16.2f}")
    print("\nmedians over the successful trials; time = steps x", ob.STEP_S, "s (t_air + t_water)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
