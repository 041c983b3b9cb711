"""How well does a teacher fly when its actions are perturbed as they are in its demonstrations?

The students learn from demonstrations whose executed action is the demonstrator's plus
Gaussian noise (`action_noise` of the recipe, 0.3 in the bundled one; huauv_stack/learn/
imitation.py), and a student never copies its teacher exactly. A teacher that arrives only
when flown exactly gives students that do not: bba-glide-near scores 217/240 on the validation
suite against bba-glide-late's 211/240, and its students scored 198 and 195 against 206 and
205 (docs/agents.md, "A nearer teacher"). This flies each BBA variant on the validation suite
with that noise on every executed action, as a cheaper proxy for its students than training
them.

    .venv/bin/python benchmarks/teacher_noise.py [--variants bba-glide-late,bba-glide-near]
        [--noise 0,0.3] [--trials-per-scenario 3] [--scenarios N] [--workers 2] [--json FILE]

A variant is a name of BBA_VARIANTS or BASE@FIELD=VALUE[;FIELD=VALUE] (a BbaParams change of
one, e.g. bba-glide-late@follow_m=1.2). Trial i of a (scenario, task) cell resets the env with
the seed `huauv eval --suite validation` uses (seed 0), so noise 0 flies exactly its trials; the
noise draws come from a generator seeded by the trial seed, the same for every variant. EKF in
the loop, wind and sensor noise on, as in the evaluation. The test suite is never flown here.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

NOISE_STREAM = 7  # second word of the noise generator's seed, so it never equals the env's stream


def noisy_trial(job: tuple) -> tuple[bool, str]:
    """One trial of a BBA whose every executed action carries N(0, noise_std) (policy units,
    clipped to [-1, 1]); returns (arrived, end reason as the evaluation words it)."""
    import numpy as np

    from huauv_stack.companion.bba import BBA
    from huauv_stack.learn.env import nav_context
    from huauv_stack.learn.evaluation import fly_trial, trial_env
    from huauv_stack.learn.imitation import noisy

    params, scenario, task, trial_seed, noise_std = job
    env = trial_env(scenario, task, "ekf")
    bba = BBA(params)
    rng = np.random.default_rng([trial_seed, NOISE_STREAM])

    def act(obs, info):
        action = bba.act(obs, nav_context(env, info))
        return noisy(action, noise_std, rng) if noise_std > 0.0 else action

    flight = fly_trial(env, act, trial_seed)
    return bool(flight.info["arrived"]), flight.end


def run(variants: list[str], noises: list[float], files: list[Path], trials_per_scenario: int,
        workers: int, progress: bool = True) -> list[dict]:
    """One row per (variant, noise): validation successes, trials and the misses by reason."""
    from tqdm import tqdm

    from huauv_stack.companion.bba import variant_params
    from huauv_stack.learn.evaluation import TRIAL_SEED_STRIDE, trial_map

    seeds = [0 * TRIAL_SEED_STRIDE + i for i in range(trials_per_scenario)]
    cells = [(str(f), t) for f in files for t in ("air-water", "water-air")]
    rows = []
    with trial_map(workers) as fly:
        for spec in variants:
            params = variant_params(spec)  # checked by main
            for std in noises:
                jobs = [(params, f, t, s, std) for f, t in cells for s in seeds]
                results = list(tqdm(fly(noisy_trial, jobs), total=len(jobs), desc=f"{spec} noise {std:g}",
                                    disable=not progress, leave=False))
                misses = Counter(end for ok, end in results if not ok)
                by_task = {t: sum(ok for (_, _, tt, *_), (ok, _) in zip(jobs, results, strict=True) if tt == t)
                           for t in ("air-water", "water-air")}
                rows.append({"variant": spec, "noise_std": std, "successes": sum(ok for ok, _ in results),
                             "trials": len(results), "by_task": by_task, "misses": dict(misses.most_common())})
    return rows


def format_table(rows: list[dict]) -> str:
    lines = ["| variant | action noise (std) | validation | A-W | W-A | misses |",
             "| --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        why = "; ".join(f"{n} {k}" for k, n in r["misses"].items()) or "none"
        lines.append(f"| {r['variant']} | {r['noise_std']:g} | {r['successes']}/{r['trials']} | "
                     f"{r['by_task']['air-water']} | {r['by_task']['water-air']} | {why} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from huauv_stack.companion.bba import VARIANT_SPEC, variant_params

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variants", default="bba-glide-late,bba-glide-near",
                    help=f"comma-separated, each {VARIANT_SPEC}")
    ap.add_argument("--noise", default="0,0.3", help="action noise std values (policy units), comma-separated")
    ap.add_argument("--trials-per-scenario", type=int, default=3, help="trials per scenario and task (default 3)")
    ap.add_argument("--scenarios", type=int, default=None, help="only the first N validation scenarios")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", type=Path, default=None, help="write the rows here")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    try:
        noises = [float(v) for v in args.noise.split(",")]
        for v in variants:
            variant_params(v)
    except ValueError as err:
        ap.error(f"--variants/--noise: {err}")
    if not variants or any(not 0.0 <= n <= 2.0 for n in noises):
        ap.error(f"--noise: values in [0, 2] (policy units), got {args.noise!r}; --variants: at least one")
    if args.trials_per_scenario < 1 or args.workers < 1 or (args.scenarios is not None and args.scenarios < 1):
        ap.error("--trials-per-scenario, --workers and --scenarios must be >= 1")

    from huauv_stack.learn.evaluation import write_suite_scenarios

    files = write_suite_scenarios("validation", ROOT / "out" / "suites" / "validation", count=args.scenarios)
    t0 = time.time()
    rows = run(variants, noises, files, args.trials_per_scenario, args.workers, progress=not args.no_progress)
    print(f"validation suite, {len(files)} scenarios x both tasks x {args.trials_per_scenario} trials; "
          f"EKF, evaluation seed 0; {time.time() - t0:.0f} s\n")
    print(format_table(rows))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
