"""A perfect student's share of the flight: the teacher itself flown as the supervised policy.

`huauv demo` asks that the learned policy fly >= 90 % of each leg's steps under the supervisor
(docs/supervisor.md), and the students fly 56-79 % (benchmarks/supervisor_share.py). A student
that copied its teacher exactly could do no better than the teacher does in its place: this
flies a BBA variant as the supervisor's primary (the supervisor's own fallback, `bba`, takes
over on a fault as it does for a student) and counts the primary's steps, the hand-overs and
their reasons. `--no-sensor-noise` flies the same trials with noise-free ranges and IMU, which
tells the hand-overs that the range noise causes from the ones the flight itself does.

    .venv/bin/python benchmarks/teacher_share.py [--teachers bba-glide-late] [--trials 20]
        [--scenarios env1,env2] [--no-sensor-noise] [--supervisor-param NAME=VALUE ...]
        [--workers 2] [--json FILE]

A teacher is a BBA_VARIANTS name or BASE@FIELD=VALUE[;FIELD=VALUE]. Trial i resets the env with
the seed `huauv eval --seed 0` uses; EKF in the loop, wind on, as `huauv eval --supervised`.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

TASKS = ("air-water", "water-air")


class TeacherAsPolicy:
    """A BBA behind the learned policy's interface, `act(obs)`: the supervisor asks its primary
    for an action from the observation alone, and the BBA also reads the step's NavContext,
    which the trial loop sets before every call."""

    def __init__(self, params):
        from huauv_stack.companion.bba import BBA

        self.bba = BBA(params)
        self.context = None

    def reset(self) -> None:
        self.bba.reset()

    def act(self, obs):
        return self.bba.act(obs, self.context)


def supervised_trial(job: tuple) -> dict:
    """One supervised flight of a teacher; returns arrived, collided, steps, the primary's
    steps and the reason of every hand-over to the fallback (numbers replaced by #)."""
    from huauv_stack.companion.supervisor import SupervisedPolicy, SupervisorParams
    from huauv_stack.learn.env import nav_context
    from huauv_stack.learn.evaluation import fly_trial, trial_env

    params, scenario, task, trial_seed, sensor_noise, overrides = job
    env = trial_env(scenario, task, "ekf", sensor_noise)
    teacher = TeacherAsPolicy(params)
    sup = SupervisedPolicy(teacher, SupervisorParams.from_cli(overrides))
    sup.reset()

    def act(obs, info):
        teacher.context = nav_context(env, info)
        return sup.act(obs, teacher.context, position_cov=info["estimate_cov_m2"])

    info = fly_trial(env, act, trial_seed).info
    reasons = [re.sub(r"\d+(\.\d+)?", "#", why) for s in sup.switches if s.to_mode == "bba" for why in s.reasons]
    return {"arrived": bool(info["arrived"]), "collided": bool(info["collided"]), "steps": env.steps,
            "primary_steps": int(sup.sup.steps_in_mode.get("policy", 0)), "handover_reasons": reasons}


def summarize(teacher: str, scenario: str, task: str, sensor_noise: bool, results: list[dict]) -> dict:
    shares = [r["primary_steps"] / r["steps"] for r in results]
    return {"teacher": teacher, "scenario": scenario, "task": task, "sensor_noise": sensor_noise,
            "trials": len(results), "successes": sum(r["arrived"] for r in results),
            "collisions": sum(r["collided"] for r in results),
            "share_mean": sum(shares) / len(shares), "share_min": min(shares),
            "arrived_primary_90": sum(r["arrived"] and s >= 0.9 for r, s in zip(results, shares, strict=True)),
            "handovers": sum(len(r["handover_reasons"]) for r in results),
            "handover_reasons": dict(Counter(w for r in results for w in r["handover_reasons"]).most_common())}


def format_table(rows: list[dict]) -> str:
    lines = ["| teacher | scenario | task | sensor noise | arrived | collisions | primary's share (lowest) "
             "| arrived at >= 90 % | hand-overs |", "| --- " * 9 + "|"]
    for r in rows:
        lines.append(f"| {r['teacher']} | {r['scenario']} | {r['task']} | {'on' if r['sensor_noise'] else 'off'} "
                     f"| {r['successes']}/{r['trials']} | {r['collisions']} | {100 * r['share_mean']:.0f} % "
                     f"({100 * r['share_min']:.0f} %) | {r['arrived_primary_90']} | {r['handovers']} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from huauv_stack.companion.bba import VARIANT_SPEC, variant_params

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--teachers", default="bba-glide-late",
                    help=f"comma-separated, each {VARIANT_SPEC}")
    ap.add_argument("--trials", type=int, default=20, help="trials per scenario and task (default 20)")
    ap.add_argument("--scenarios", default="env1,env2", help="comma-separated scenario names or TOML paths")
    ap.add_argument("--no-sensor-noise", action="store_true", help="also fly every cell with noise-free sensors")
    ap.add_argument("--supervisor-param", action="append", default=[], metavar="NAME=VALUE",
                    help="a SupervisorParams override (repeatable), as `huauv eval --supervisor-param`")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", type=Path, default=None, help="write the rows here")
    args = ap.parse_args(argv)

    from huauv_stack.companion.supervisor import SupervisorParams
    from huauv_stack.learn.evaluation import TRIAL_SEED_STRIDE, trial_map
    from sim.scenario import ScenarioError, load_scenario

    teachers = [t.strip() for t in args.teachers.split(",") if t.strip()]
    scenarios = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    try:
        params = {t: variant_params(t) for t in teachers}
        SupervisorParams().with_overrides(args.supervisor_param)
        for s in scenarios:
            load_scenario(s)
    except (ValueError, ScenarioError) as err:
        ap.error(str(err))
    if not teachers or not scenarios or args.trials < 1 or args.workers < 1:
        ap.error("--teachers and --scenarios must name at least one; --trials and --workers must be >= 1")
    noise_modes = (True, False) if args.no_sensor_noise else (True,)
    t0, rows = time.time(), []
    with trial_map(args.workers) as fly:
        for teacher in teachers:
            for noise in noise_modes:
                for scenario in scenarios:
                    for task in TASKS:
                        jobs = [(params[teacher], scenario, task, 0 * TRIAL_SEED_STRIDE + i, noise,
                                 tuple(args.supervisor_param)) for i in range(args.trials)]
                        rows.append(summarize(teacher, scenario, task, noise, list(fly(supervised_trial, jobs))))
                        print(format_table(rows[-1:]).splitlines()[-1], file=sys.stderr, flush=True)
    overrides = " ".join(args.supervisor_param) or "none"
    print(f"EKF, wind, evaluation seed 0, {args.trials} trials per cell; supervisor overrides: {overrides}; "
          f"{time.time() - t0:.0f} s\n")
    print(format_table(rows))
    print("\nHand-over reasons (numbers as #):")
    for r in rows:
        why = "; ".join(f"{n} {k}" for k, n in r["handover_reasons"].items()) or "none"
        print(f"- {r['teacher']} {r['scenario']} {r['task']} noise {'on' if r['sensor_noise'] else 'off'}: {why}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
