"""Starts and targets beside a structure: each policy on a suite's scenarios as they are and with a
structure 0.6-0.8 m beside their endpoints, paired (issue 16; docs/scenarios.md "Structures beside an
endpoint").

The suites keep every obstacle ENDPOINT_CLEARANCE_M (0.8 m) from every start and target; env2's
water-to-air start is 0.67 m from its underwater pipe. `generate(seed, beside_fraction=1)` adds,
to each endpoint where one fits, a pipe, riser or wall that close (drawn from a second RNG stream,
so every other obstacle is the suite's). This flies the seeds where one was placed, both ways,
with the same trials (EKF, evaluation seed 0):

    .venv/bin/python benchmarks/beside_probe.py [--suite validation] [--policies P1,P2]
        [--trials-per-scenario 1] [--workers 2] [--json FILE] [--list-misses]

The difference between the two columns is what the structures beside the endpoints cost each
policy. Only `validation` and `train` may be probed: the test suite is reported only.
`--list-misses` flies each policy's first trial of every beside scenario and task again and prints
each miss: how it ended, its steps, the start's and target's clearance to the nearest obstacle,
and how far from the target it ended.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from huauv_stack.learn.evaluation import count_misses, format_misses, run_suite, run_trial  # noqa: E402
from sim.generator import generate, suite  # noqa: E402
from sim.scenario import load_scenario, write_scenario_file  # noqa: E402

DEFAULT_POLICIES = "bba-glide-wide,bundled:td3-lstm,bundled:sac-lstm"


def scenario_pairs(suite_name: str, out: Path, count: int | None) -> tuple[list[Path], list[Path], int]:
    """(plain files, beside files, structures placed) for the suite's seeds where at least one
    structure was placed beside an endpoint."""
    plain, beside, placed = [], [], 0
    seeds = suite(suite_name).seeds
    for seed in seeds[:count] if count else seeds:
        g = generate(seed, beside_fraction=1.0)
        n = sum(f.role == "beside" for f in g.features)
        if n:
            placed += n
            plain.append(write_scenario_file(generate(seed).scenario, out / "plain"))
            beside.append(write_scenario_file(g.scenario, out / "beside"))
    return plain, beside, placed


def list_misses(policy: str, files: list[Path]) -> list[dict]:
    """Every missed (scenario, task) of trial 0 (evaluation seed 0, EKF), with where it ended."""
    out = []
    for f in files:
        scn = load_scenario(str(f))
        for task in ("air-water", "water-air"):
            r = run_trial(policy, str(f), task, 0, "ekf")
            if r.success:
                continue
            t = scn.task(task)
            clear = [scn.obstacle_clearance(q) for q in (t.start, t.target)]
            out.append({"scenario": f.stem, "task": task, "end": r.end, "steps": r.steps,
                        "start_clearance_m": round(clear[0], 2), "target_clearance_m": round(clear[1], 2),
                        "end_to_target_m": round(float(np.linalg.norm(r.trajectory_m[-1] - np.asarray(t.target))), 2)})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suite", default="validation", choices=("validation", "train"))
    ap.add_argument("--scenarios", type=int, help="only the suite's first N seeds")
    ap.add_argument("--policies", default=DEFAULT_POLICIES, help=f"comma-separated (default {DEFAULT_POLICIES})")
    ap.add_argument("--trials-per-scenario", type=int, default=1)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "beside")
    ap.add_argument("--json", type=Path, help="write every policy's two suite results here")
    ap.add_argument("--list-misses", action="store_true", help="print every miss of trial 0 with the structures")
    args = ap.parse_args(argv)
    t0 = time.time()
    plain, beside, placed = scenario_pairs(args.suite, args.out / args.suite, args.scenarios)
    print(f"# {args.suite}: {len(beside)} scenarios with {placed} structures beside an endpoint", flush=True)
    results = {}
    print(f"{'policy':40s} {'as they are':>12s} {'beside':>12s}  misses beside")
    for policy in filter(None, args.policies.split(",")):
        rows = {kind: run_suite(policy, f"{args.suite}-{kind}", files, trials_per_scenario=args.trials_per_scenario,
                                localization="ekf", workers=args.workers, progress=False)
                for kind, files in (("plain", plain), ("beside", beside))}
        results[policy] = rows
        p, b = rows["plain"], rows["beside"]
        print(f"{policy:40s} {p['successes']:>5d}/{p['trials']:<6d} {b['successes']:>5d}/{b['trials']:<6d}  "
              f"{format_misses(count_misses(b['rows']))}", flush=True)
    misses = {}
    if args.list_misses:
        for policy in results:
            misses[policy] = list_misses(policy, beside)
            print(f"# {policy}: misses of trial 0 with the structures")
            for m in misses[policy]:
                print(f"  {m['scenario']} {m['task']:9s} {m['end']:55s} {m['steps']:3d} steps, start "
                      f"{m['start_clearance_m']:.2f} m and target {m['target_clearance_m']:.2f} m from a structure, "
                      f"ended {m['end_to_target_m']:.2f} m from the target")
    print(f"# {time.time() - t0:.0f} s wall, EKF, evaluation seed 0, "
          f"{args.trials_per_scenario} trial(s) a scenario and task")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        for rows in results.values():
            for r in rows.values():
                r.pop("rows", None)
        args.json.write_text(json.dumps({"suite": args.suite, "scenarios": len(beside), "placed": placed,
                                         "trials_per_scenario": args.trials_per_scenario,
                                         "results": results, "misses": misses}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
