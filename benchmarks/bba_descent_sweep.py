"""How late should the gliding BBA begin its descent? bba-glide with `descend_within_m`
(companion/bba.py) swept on the validation suite (40 scenarios x both tasks, one trial each) and
env1 air-water, EKF in the loop, evaluation seed 0: the figures docs/navigation.md chose
bba-glide-late's 2 m by. inf is bba-glide itself (the descent begins at once).

    .venv/bin/python benchmarks/bba_descent_sweep.py [--values 0.5,1,1.5,2,3,inf]
        [--env1-trials 10] [--trials-per-scenario 1] [--climb-first-m 1.0] [--workers 1] [--json FILE]

Any other field of BbaParams can be swept the same way from any variant, e.g.
    .venv/bin/python benchmarks/bba_descent_sweep.py --base bba-glide-late --param above_target_m --values 1.3,1,0.7
and other fields held at a value with --set FIELD=VALUE (repeatable).

Each value is flown as a BBA variant added to the registry (BBA_VARIANTS) for this process,
through the same evaluation code as `huauv eval --suite validation`. The test suite is never
flown here: it is for reporting only.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def sweep_row(base: str, held: list[str], base_climb_first_m: float, param: str, value: float,
              suite: dict, env1: dict) -> dict:
    """One value's record: the validation suite's and the env1 A-W row's figures (run_suite's and
    run_row's dicts). The swept field goes in after the base's climb_first_m, so that a sweep of
    climb_first_m records the value flown."""
    time_s = (env1["t_air_mean"] + env1["t_water_mean"]) if env1["successes"] else math.nan
    return {"base": base, "set": held, "climb_first_m": base_climb_first_m, param: value,
            "validation_successes": suite["successes"], "validation_trials": suite["trials"],
            "validation_misses": suite["misses"], "env1_aw_successes": env1["successes"],
            "env1_aw_trials": env1["trials"], "env1_aw_time_s": round(time_s, 2)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default="bba-glide", help="the BBA variant (BBA_VARIANTS) the values change")
    ap.add_argument("--param", default="descend_within_m", help="the BbaParams field swept")
    ap.add_argument("--values", default="0.5,1,1.5,2,3,inf", help="the field's values, comma-separated")
    ap.add_argument("--env1-trials", type=int, default=10, help="env1 air-water trials per value")
    ap.add_argument("--trials-per-scenario", type=int, default=1,
                    help="validation trials per scenario and task (default 1)")
    ap.add_argument("--climb-first-m", type=float, default=None,
                    help="climb_first_m for every value (default: bba-glide's)")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="another number field of BbaParams held at VALUE for every value (repeatable)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    try:
        values = [float(v) for v in args.values.split(",")]
    except ValueError:
        ap.error(f"--values: comma-separated numbers (inf allowed), got {args.values!r}")
    if any(not v > 0.0 for v in values):
        ap.error(f"--values: every value must be > 0, got {args.values!r}")

    from huauv_stack.companion.bba import BBA_VARIANTS, variant_params
    from huauv_stack.learn.evaluation import run_row, run_suite, write_suite_scenarios

    held = f"climb_first_m={args.climb_first_m!r};" if args.climb_first_m is not None else ""
    held += "".join(f"{change};" for change in args.set)  # the fields every value keeps
    try:  # the base variant and the field, checked as every value will be
        base = variant_params(f"{args.base}@{held}")
        variant_params(f"{args.base}@{held}{args.param}=1")
    except ValueError as err:
        ap.error(f"--base/--param/--climb-first-m/--set: {err}")
    files = write_suite_scenarios("validation", ROOT / "out" / "suites" / "validation")
    rows, t0 = [], time.time()
    for v in values:
        name = f"{args.base}@{held}{args.param}={v:g}"
        BBA_VARIANTS[name] = variant_params(f"{args.base}@{held}{args.param}={v!r}")
        suite = run_suite(name, "validation", files, trials_per_scenario=args.trials_per_scenario,
                          localization="ekf", workers=args.workers, progress=False)
        env1 = run_row(name, "env1", "air-water", trials=args.env1_trials, seed=0, localization="ekf",
                       workers=args.workers, progress=False)[0]
        rows.append(sweep_row(args.base, args.set, base.climb_first_m, args.param, v, suite, env1))
        print(f"# {name}: validation {suite['successes']}/{suite['trials']}, env1 A-W "
              f"{env1['successes']}/{env1['trials']} in {rows[-1]['env1_aw_time_s']:.2f} s", file=sys.stderr,
              flush=True)
    held_note = "".join(f", {change}" for change in args.set)
    print(f"{args.base}, climb_first_m {base.climb_first_m:g}{held_note}; EKF, evaluation seed 0; "
          f"{time.time() - t0:.0f} s\n")
    print(f"| {args.param} | validation | env1 A-W | env1 A-W time (s) |")
    print("| --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r[args.param]:g} | {r['validation_successes']}/{r['validation_trials']} | "
              f"{r['env1_aw_successes']}/{r['env1_aw_trials']} | {r['env1_aw_time_s']:.2f} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
