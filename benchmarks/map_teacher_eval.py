"""How well does the map teacher fly? huauv_stack/learn/map_teacher.py on a suite or a scenario,
through the evaluation's own env and trial loop (eval mode, wind, the observation from the EKF;
the teacher itself reads the true pose and the map, which no policy can).

    .venv/bin/python benchmarks/map_teacher_eval.py --suite validation --trials-per-scenario 3 --workers 2
    .venv/bin/python benchmarks/map_teacher_eval.py --scenario env1 --trials 10 --workers 2
    .venv/bin/python benchmarks/map_teacher_eval.py --scenario env2 --trials 10 --set water_cost=2

Trial i of every (scenario, task) runs reset(seed = seed * TRIAL_SEED_STRIDE + i), as `huauv eval`'s
rows do, so a trial here and the same trial of a policy's row start alike. It prints the
successes, each task's mean mission time (t_air + t_water over arrivals), the misses by end
reason and the median closest range. The test suite is for reporting only: choose nothing by it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from huauv_stack.learn.evaluation import TRIAL_SEED_STRIDE, fly_trial, trial_env, trial_map  # noqa: E402
from huauv_stack.learn.map_teacher import MAP_TEACHERS, MapTeacher, MapTeacherParams, teacher_pose  # noqa: E402

TASKS = ("air-water", "water-air")
_TEACHERS: dict = {}


def fly(job) -> dict:
    scenario, task, trial_seed, name, changes = job
    env = trial_env(scenario, task, "ekf")
    teacher = _TEACHERS.get((name, changes))
    if teacher is None:
        teacher = _TEACHERS[(name, changes)] = MapTeacher(dataclasses.replace(MAP_TEACHERS[name], **dict(changes)))
    flight = fly_trial(env, lambda obs, info: teacher.act(obs, teacher_pose(env, info)), trial_seed)
    info = flight.info
    return {"scenario": Path(scenario).stem, "task": task, "trial_seed": trial_seed, "arrived": bool(info["arrived"]),
            "end": flight.end, "mission_s": float(info["t_air_s"] + info["t_water_s"]),
            "closest_range_m": float(flight.closest_range_m)}


def summary(results: list[dict]) -> dict:
    by_task = {}
    for task in TASKS:
        rs = [r for r in results if r["task"] == task]
        ok = [r["mission_s"] for r in rs if r["arrived"]]
        by_task[task] = {"trials": len(rs), "successes": len(ok),
                         "mission_s_mean": round(float(np.mean(ok)), 2) if ok else None}
    return {"trials": len(results), "successes": sum(r["arrived"] for r in results), "by_task": by_task,
            "misses": dict(Counter(r["end"] for r in results if not r["arrived"]).most_common()),
            "closest_range_m_median": round(float(np.median([r["closest_range_m"] for r in results])), 3)}


def _value(kind, text: str):
    if kind in (bool, "bool"):
        if text.lower() not in ("true", "false"):
            raise ValueError(text)
        return text.lower() == "true"
    return text if kind in (str, "str") else float(text)


def _changes(items: list[str]) -> tuple[tuple[str, object], ...]:
    kinds = {f.name: f.type for f in dataclasses.fields(MapTeacherParams)}
    names = set(kinds)
    out = []
    for item in items:
        name, eq, value = item.partition("=")
        if not eq or name not in names:
            fields = ", ".join(sorted(names))
            raise SystemExit(f"--set {item!r}: not FIELD=VALUE of a MapTeacherParams field ({fields})")
        try:
            out.append((name, _value(kinds[name], value)))
        except ValueError:
            raise SystemExit(f"--set {item!r}: {value!r} is not a {kinds[name]}") from None
    return tuple(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    where = ap.add_mutually_exclusive_group(required=True)
    where.add_argument("--suite", choices=("validation", "test"))
    where.add_argument("--scenario", help="a scenario name or file (env1, env2, ...)")
    ap.add_argument("--trials", type=int, default=10, help="trials per task with --scenario")
    ap.add_argument("--trials-per-scenario", type=int, default=1, help="trials per scenario and task with --suite")
    ap.add_argument("--seed", type=int, default=0, help="evaluation seed")
    ap.add_argument("--teacher", default="map", choices=tuple(MAP_TEACHERS), help="the map teacher (default map)")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="a MapTeacherParams field changed (repeatable)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--list-misses", action="store_true", help="print each missed trial")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    changes = _changes(args.set)
    if args.suite:
        from huauv_stack.learn.evaluation import write_suite_scenarios

        files = [str(p) for p in write_suite_scenarios(args.suite, ROOT / "runs" / "suites" / args.suite)]
        per = args.trials_per_scenario
    else:
        files, per = [args.scenario], args.trials
    if per < 1:
        raise SystemExit("trials must be >= 1")
    jobs = [(f, t, args.seed * TRIAL_SEED_STRIDE + i, args.teacher, changes)
            for f in files for t in TASKS for i in range(per)]
    t0 = time.perf_counter()
    with trial_map(args.workers) as run:
        results = list(run(fly, jobs))
    out = {"teacher": args.teacher, "where": args.suite or args.scenario, "seed": args.seed, "set": dict(changes),
           **summary(results), "wall_s": round(time.perf_counter() - t0, 1)}
    print(f"{args.teacher} {dict(changes) or ''} on {out['where']} (evaluation seed {args.seed}, EKF): "
          f"{out['successes']}/{out['trials']}, {out['wall_s']} s")
    for task, row in out["by_task"].items():
        print(f"  {task}: {row['successes']}/{row['trials']}, mission time {row['mission_s_mean']} s")
    print(f"  closest range, median over trials: {out['closest_range_m_median']} m")
    print("  misses by end reason: " + ("; ".join(f"{n} {k}" for k, n in out["misses"].items()) or "none"))
    if args.list_misses:
        for r in results:
            if not r["arrived"]:
                print(f"    {r['scenario']} {r['task']} trial seed {r['trial_seed']}: {r['end']}")
    if args.json:
        args.json.write_text(json.dumps({**out, "results": results}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
