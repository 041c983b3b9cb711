"""Where a benchmark that flies its own trial function flies: a suite (both tasks) or one
scenario (one task or both), trial i of a (scenario, task) seeded reset(seed = seed * 100003 + i)
as `huauv eval` seeds it. Shared by stall_count.py and tie_commitment.py."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from huauv_stack.learn.evaluation import TRIAL_SEED_STRIDE, write_suite_scenarios

ROOT = Path(__file__).resolve().parents[1]
TASKS = ("air-water", "water-air")


def add_flight_args(ap: argparse.ArgumentParser, trials_per_scenario: int, seed: int) -> None:
    ap.add_argument("--suite", default="validation")
    ap.add_argument("--scenario", help="one scenario (a name or a file) instead of the suite")
    ap.add_argument("--task", choices=TASKS, help="with --scenario: one task (default both)")
    ap.add_argument("--trials-per-scenario", type=int, default=trials_per_scenario)
    ap.add_argument("--seed", type=int, default=seed)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", type=Path)


def flight_cells(ap: argparse.ArgumentParser, args) -> tuple[str, list[tuple[str, str, int]]]:
    """What the flight arguments name, in words, and its (scenario file, task, trial seed) jobs;
    bad values end in ap.error."""
    for name in ("trials_per_scenario", "workers"):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.task and not args.scenario:
        ap.error("--task goes with --scenario (a suite flies both tasks)")
    files = ([args.scenario] if args.scenario else
             [str(p) for p in write_suite_scenarios(args.suite, ROOT / "runs" / "suites" / args.suite)])
    tasks = (args.task,) if args.task else TASKS
    jobs = [(f, t, args.seed * TRIAL_SEED_STRIDE + i) for f in files for t in tasks
            for i in range(args.trials_per_scenario)]
    where = (f"{args.scenario or args.suite}: {len(files)} scenario(s) x {len(tasks)} task(s) x "
             f"{args.trials_per_scenario} trial(s), EKF, evaluation seed {args.seed}")
    return where, jobs


def write_json(path: Path | None, out: dict) -> None:
    """The benchmark's figures as JSON at `path` (its folder made), where --json asked for it."""
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(out, indent=1))
