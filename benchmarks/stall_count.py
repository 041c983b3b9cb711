"""Where a policy stops and stays: stalls over a suite's trials (issue 16).

A *stall* is a step whose command moves the vehicle nowhere (benchmarks/teacher_disagreement.py,
`is_stall`: under 0.02 m/s forward, 0.05 m/s vertical and 0.05 rad of yaw). A hover in front of
a wall, the fixed point docs/agents.md traces ("Why td3-lstm hovers", "A teacher without the
crawl"), is a long run of them; a trial that sits in one until its step limit is a time-out, but
one that sits in it for 20 s and then gets free is an arrival, and a selection that counts
arrivals does not see it. This flies each policy over the suite as `huauv eval --suite` does
(eval mode, wind, EKF, trial i of a scenario seeded reset(seed = seed * 100003 + i)) and counts,
per trial, the stalled steps and the longest run of them.

    .venv/bin/python benchmarks/stall_count.py --policies bundled:td3-lstm,bba-glide-swift \\
        [--suite validation | --scenario env2 --task water-air] [--trials-per-scenario 1] [--seed 0]
        [--min-run 20] [--workers 2] [--json FILE]

Columns: trials; arrived; stalled steps (all trials); trials with a run of at least --min-run
stalled steps (2 s at 10 Hz), and how many of those still arrived; the longest run. Reported
only: on validation it is a signal a selection could use, on any other scene an explanation.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from flights import add_flight_args, flight_cells, write_json  # noqa: E402
from teacher_disagreement import is_stall  # noqa: E402

from huauv_stack.companion import observation as ob  # noqa: E402
from huauv_stack.companion.loader import PolicySpecError  # noqa: E402
from huauv_stack.learn.env import nav_context  # noqa: E402
from huauv_stack.learn.evaluation import (  # noqa: E402
    fly_trial,
    keep_envs_of,
    load_nav_policy,
    trial_env,
    trial_map,
    worker_policy,
)


def longest_run(flags: list[bool]) -> int:
    """The most consecutive True values."""
    best = run = 0
    for f in flags:
        run = run + 1 if f else 0
        best = max(best, run)
    return best


def stall_trial(job: tuple[str, str, str, int]) -> dict:
    """One trial of `policy` on (scenario, task): how it ended and where it stalled."""
    policy_spec, scenario, task, trial_seed = job
    keep_envs_of(scenario)  # one scenario's envs at a time, as run_suite keeps them
    policy, env = worker_policy(policy_spec), trial_env(scenario, task, "ekf")
    stalls: list[bool] = []

    def act(obs, info):
        action = policy.act(obs, nav_context(env, info))
        stalls.append(is_stall(ob.scale_action(action)))
        return action

    policy.reset()
    flight = fly_trial(env, act, trial_seed)
    return {"scenario": Path(scenario).stem, "task": task, "trial_seed": trial_seed,
            "arrived": bool(flight.info["arrived"]), "end": flight.end, "steps": len(stalls),
            "stalled_steps": int(sum(stalls)), "longest_stall_steps": longest_run(stalls)}


def summarize(trials: list[dict], min_run: int) -> dict:
    long = [t for t in trials if t["longest_stall_steps"] >= min_run]
    return {"trials": len(trials), "arrived": sum(t["arrived"] for t in trials),
            "stalled_steps": sum(t["stalled_steps"] for t in trials),
            "long_stall_trials": len(long), "long_stall_arrived": sum(t["arrived"] for t in long),
            "longest_stall_steps": max((t["longest_stall_steps"] for t in trials), default=0)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policies", required=True, help="comma-separated policy specs (files, bundled:NAME, BBA names)")
    add_flight_args(ap, trials_per_scenario=1, seed=0)
    ap.add_argument("--min-run", type=int, default=20, help="stalled steps in a row that count as a long stall")
    args = ap.parse_args(argv)
    if args.min_run < 1:
        ap.error(f"--min-run must be >= 1, got {args.min_run}")
    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    for p in policies:  # a bad spec fails here, before any trial, with the loader's message
        try:
            load_nav_policy(p)
        except PolicySpecError as err:
            ap.error(str(err))
    t0 = time.time()
    where, cells = flight_cells(ap, args)
    out = {"flights": where, "min_run": args.min_run, "policies": {}}
    print(f"# {where}; a long stall: >= {args.min_run} stalled steps in a row")
    print(f"{'policy':70s} {'trials':>6s} {'arrived':>7s} {'stalled steps':>13s} {'long stalls':>11s} "
          f"{'of them arrived':>15s} {'longest':>7s}")
    for p in policies:
        with trial_map(args.workers) as tmap:
            trials = list(tmap(stall_trial, [(p, *cell) for cell in cells]))
        s = summarize(trials, args.min_run)
        out["policies"][p] = {**s, "trials_detail": trials}
        print(f"{p:70s} {s['trials']:6d} {s['arrived']:7d} {s['stalled_steps']:13d} {s['long_stall_trials']:11d} "
              f"{s['long_stall_arrived']:15d} {s['longest_stall_steps']:7d}", flush=True)
    print(f"# {time.time() - t0:.0f} s wall")
    write_json(args.json, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
