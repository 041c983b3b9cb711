"""How close to a structure each task starts: the training scenarios against env2 (issue 16).

The bundled sac-lstm misses env2's water-to-air task in 98 of 100 trials, all near the start,
which is under water 0.67 m from the surface of env2's underwater pipe (0.5 m below its axis and
0.65 m beside it), a pipe that its forward sonar does not see at the start (docs/agents.md, "A
wider teacher"). Training episodes start at a scenario's task start (jittered a little,
huauv_stack/learn/env.py), so whether the recipe ever showed a student such a start is a
property of the scenarios. This prints, per task and scenario set, how many starts lie within
each threshold of an obstacle's surface (Scenario.obstacle_clearance: the tank's walls, floor and
top left out), and the closest of the live sensor's 20 ranges at reset (eval mode: the exact start, no
wind; one reading of the range noise, seed 0): a start can be near a structure the ring does
not see.

    .venv/bin/python benchmarks/start_clearance.py [--train 200] [--thresholds 0.6,0.8,1.0]
        [--json FILE]

Sets: env1 and env2; the `train` suite's first --train scenarios (the bundled recipe trains on
200, `randomize_scenarios`); the `validation` suite (40). The test suite is never looked at.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from huauv_stack.companion import observation as ob  # noqa: E402
from huauv_stack.learn.env import NavEnv  # noqa: E402
from huauv_stack.learn.evaluation import write_suite_scenarios  # noqa: E402

TASKS = ("air-water", "water-air")


def start_reading(scenario: str, task: str) -> tuple[float, float]:
    """At the task's start: the distance to the nearest obstacle's surface and the closest of
    the live sensor's 20 ranges (both m)."""
    env = NavEnv(scenario=scenario, task=task, wind=False)
    obs, _ = env.reset(seed=0)
    nearest = env.scenario.obstacle_clearance(np.asarray(env.scenario.task(task).start, float))
    return nearest, float(obs[: ob.N_RANGES].min())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--train", type=int, default=200, help="the train suite's first N scenarios (default 200)")
    ap.add_argument("--thresholds", default="0.6,0.8,1.0", help="closest-range thresholds in m")
    ap.add_argument("--json", type=Path, help="write every start's reading here")
    args = ap.parse_args()
    if args.train < 1:
        ap.error(f"--train must be >= 1, got {args.train}")
    try:
        thresholds = [float(t) for t in args.thresholds.split(",")]
    except ValueError:
        ap.error(f"--thresholds: comma-separated numbers in m, got {args.thresholds!r}")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        sets = {"env1": ["env1"], "env2": ["env2"],
                f"train[:{args.train}]": [str(p) for p in write_suite_scenarios("train", Path(tmp) / "t", args.train)],
                "validation": [str(p) for p in write_suite_scenarios("validation", Path(tmp) / "v")]}
        readings = {name: {task: [start_reading(s, task) for s in files] for task in TASKS}
                    for name, files in sets.items()}
    cols = " | ".join(f"obstacle < {t:g} m" for t in thresholds)
    print(f"| set | task | starts | {cols} | nearest obstacle (m) | ranges < {thresholds[0]:g} m |")
    print("| --- | --- | --- | " + " | ".join("---" for _ in thresholds) + " | --- | --- |")
    for name, by_task in readings.items():
        for task, rs in by_task.items():
            near = [n for n, _ in rs]
            counts = " | ".join(str(sum(n < t for n in near)) for t in thresholds)
            seen = sum(r < thresholds[0] for _, r in rs)
            print(f"| {name} | {task} | {len(rs)} | {counts} | {min(near):.2f} | {seen} |")
    print(f"# wall {time.perf_counter() - t0:.0f} s")
    if args.json:
        rows = {n: {t: [{"nearest_obstacle_m": round(d, 3), "closest_range_m": round(r, 3)} for d, r in rs]
                    for t, rs in bt.items()} for n, bt in readings.items()}
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
