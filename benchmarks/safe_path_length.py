"""How long is the shortest way that keeps a clearance? The map teacher's grid (0.1 m voxels,
no extra cost near faces, water no dearer) walked from a task's start down its cost-to-go: the
way's horizontal length against the straight line's, per clearance. For env1 air-to-water it
bounds the mission time from below: the horizontal leg at 0.25 m/s, ending 0.5 m short.

    .venv/bin/python benchmarks/safe_path_length.py [--scenario env1] [--task air-water]
        [--clearances 0.5,0.55,0.6,0.65,0.7]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from huauv_stack.companion import observation as ob  # noqa: E402
from huauv_stack.learn.map_teacher import MapTeacher, MapTeacherParams  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402


def way_m(scenario: str, task: str, clearance_m: float) -> tuple[float, float]:
    """(horizontal length of the shortest way keeping clearance_m, the straight line's), m."""
    scn = load_scenario(scenario)
    t = scn.task(task)
    p = dataclasses.replace(MapTeacherParams(), near_cost=0.0, water_cost=1.0, min_clearance_m=clearance_m,
                            voxel_m=0.1)
    field = MapTeacher(p)._field(scn, t.target)
    g = field.grid
    here, pts = g.flat(g.index(t.start)), [np.asarray(t.start, float)]
    for _ in range(100_000):
        nxt = field.descend(here, 1)
        if nxt == here:
            break
        here = nxt
        pts.append(g.centres[here])
    pts.append(np.asarray(t.target, float))
    seg = np.diff(np.array(pts), axis=0)
    straight = math.hypot(t.target[0] - t.start[0], t.target[1] - t.start[1])
    return float(np.hypot(seg[:, 0], seg[:, 1]).sum()), straight


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="env1")
    ap.add_argument("--task", default="air-water")
    ap.add_argument("--clearances", default="0.5,0.55,0.6,0.65,0.7")
    args = ap.parse_args(argv)
    print(f"{args.scenario} {args.task}: clearance (m), way across (m), straight (m), "
          f"horizontal leg at {ob.MAX_FORWARD_MPS} m/s ending {ob.ARRIVAL_M} m short (s)")
    for c in (float(v) for v in args.clearances.split(",")):
        way, straight = way_m(args.scenario, args.task, c)
        print(f"  {c:.2f}  {way:.2f}  {straight:.2f}  {(way - ob.ARRIVAL_M) / ob.MAX_FORWARD_MPS:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
