"""How often a suite puts a structure across the way just before a target in air (issue 16).

env2's water-to-air task has its half wall 1.4 m before the target, across the level way at the
target's height; that is where the swift probe's td3-lstm seed 0 hovers (docs/agents.md, "A
teacher without the crawl"). This counts, per suite, the tasks whose target is in air and whose
straight horizontal way at the target's height runs inside a structure between `--near-m` and
0.6 m before the target (the arrival sphere is 0.5 m), and prints the farthest such point. With
`--stalls JSON` (benchmarks/stall_count.py's output over the same suite) it also gives each
policy's trials on those tasks: arrivals and long stalls.

    .venv/bin/python benchmarks/blocked_near_target.py [--task water-air] [--near-m 2.0]
        [--train 200] [--stalls benchmarks/swift_probe/stall_validation_seed1.json]

Geometry only, no flight: reported, it chooses nothing.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from sim.generator import suite_scenarios  # noqa: E402
from sim.scenario import Scenario, load_scenario  # noqa: E402

NEAREST_M = 0.6  # nearer than this the vehicle is about to arrive (0.5 m sphere)


def blocked_before_target_m(scn: Scenario, task: str, near_m: float, samples: int = 101) -> float | None:
    """The farthest distance (m) before an air target at which the level way to it at the
    target's height runs inside a structure, within near_m; None where it does not (or the
    target is under water)."""
    t = scn.tasks[task]
    start, target = np.asarray(t.start, float), np.asarray(t.target, float)
    if target[2] < scn.tank.water_z or not scn.obstacles:
        return None
    length = float(np.linalg.norm((target - start)[:2]))
    hits = []
    for f in np.linspace(0.0, 1.0, samples):
        left = (1.0 - f) * length
        if not NEAREST_M < left <= near_m:
            continue
        p = np.array([start[0] + (target[0] - start[0]) * f, start[1] + (target[1] - start[1]) * f, target[2]])
        if min(o.signed_distance(p) for o in scn.obstacles) < 0.0:
            hits.append(left)
    return max(hits) if hits else None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", choices=("air-water", "water-air"), default="water-air")
    ap.add_argument("--near-m", type=float, default=2.0)
    ap.add_argument("--train", type=int, default=200, help="the train suite's first N scenarios (the recipe's)")
    ap.add_argument("--stalls", type=Path, help="stall_count.py JSON over the validation suite")
    args = ap.parse_args(argv)
    if not args.near_m > NEAREST_M:
        ap.error(f"--near-m must be > {NEAREST_M}, got {args.near_m}")
    if args.train < 1:
        ap.error(f"--train must be >= 1, got {args.train}")
    blocked: dict[str, set[str]] = {}
    for name, count in (("train", args.train), ("validation", None), ("test", None)):
        scns = suite_scenarios(name, count)
        hits = {s.name: d for s in scns if (d := blocked_before_target_m(s, args.task, args.near_m)) is not None}
        blocked[name] = set(hits)
        print(f"{name:10s} {len(hits):3d} of {len(scns):3d} {args.task} tasks blocked within {args.near_m} m of an "
              f"air target: " + ", ".join(f"{k} {v:.2f} m" for k, v in sorted(hits.items())))
    env2 = blocked_before_target_m(load_scenario("env2"), args.task, args.near_m)
    print(f"env2       {'blocked' if env2 is not None else 'not blocked'}"
          + (f" {env2:.2f} m before the target" if env2 is not None else ""))
    if args.stalls:
        stalls = json.loads(args.stalls.read_text())
        data, min_run = stalls["policies"], stalls.get("min_run", 20)
        print(f"# on validation's blocked {args.task} tasks ({args.stalls}): trials, arrived, long stalls")
        scenes = blocked["validation"]
        for policy, row in data.items():
            trials = [t for t in row["trials_detail"] if t["task"] == args.task and t["scenario"] in scenes]
            long_stalls = sum(t["longest_stall_steps"] >= min_run for t in trials)
            print(f"{policy:70s} {len(trials):3d} {sum(t['arrived'] for t in trials):3d} {long_stalls:3d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
