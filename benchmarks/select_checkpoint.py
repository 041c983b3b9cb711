"""Choose a training run's policy by evaluation in its training scenario or on the validation
suite, and optionally install it as a bundled policy.

    .venv/bin/python benchmarks/select_checkpoint.py RUN [RUN ...] [--trials 30] [--install NAME]
    .venv/bin/python benchmarks/select_checkpoint.py RUN/seed_* --suite validation --last 3 --install NAME

With --suite validation every snapshot flies every scenario of the validation suite, both tasks,
--trials-per-scenario trials each (docs/scenarios.md): the selection of issue 16, across seeds
and checkpoints, that never looks at env2 or the test suite.

Every snapshot RUN/policies/episode_NNNNN.npz (one per checkpoint, see huauv train) runs
--trials trials of the air-water and water-air tasks of --scenario (default env1, where the
bundled policies are trained; env2 is then never looked at) with the EKF in the loop. The
trials use evaluation seed --seed (default 1), not the tables' seed 0, so the choice is not
made on the trials that are reported. The best snapshot has the most successes over both
tasks; ties go to the shorter mean mission time, then to the later snapshot.

--install NAME copies the chosen snapshot to huauv_stack/bundled/NAME/policy.npz (or
--install-dir DIR/NAME) with the run's config.json (run_config.json), progress.csv, the
training COMMAND and its config file (train.toml), and SELECTION.md: this command and the
table it printed.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from huauv_stack.learn.evaluation import run_row, sha256_file  # noqa: E402

BUNDLED = ROOT / "huauv_stack" / "bundled"
TASKS = ("air-water", "water-air")


def _label(policy: Path) -> str:
    return str(policy.relative_to(ROOT) if policy.is_relative_to(ROOT) else policy)


def evaluate_suite(policy: Path, suite_name: str, files: list[Path], trials: int, seed: int, workers: int) -> dict:
    from huauv_stack.learn.evaluation import run_suite

    res = run_suite(str(policy), suite_name, files, trials_per_scenario=trials, seed=seed, localization="ekf",
                    workers=workers, progress=True)
    aw = [r for r in res["rows"] if r["task"] == "air-water" and r["successes"]]
    aw_time = (sum((r["t_air_mean"] + r["t_water_mean"]) * r["successes"] for r in aw)
               / sum(r["successes"] for r in aw)) if aw else None
    return {"policy": _label(policy),
            "successes": res["successes"], "trials": res["trials"],
            **{t: res["by_task"][t]["successes"] for t in TASKS},
            "aw_time_s": round(aw_time, 2) if aw_time else None, "mean_time_s": res["t_mission_mean"],
            "closest_range_median_m": res["closest_range_median_m"], "near_pass_arrivals": res["near_pass_arrivals"],
            "misses": res["misses"]}


def evaluate(policy: Path, scenario: str, trials: int, seed: int, workers: int) -> dict:
    rows = {t: run_row(str(policy), scenario, t, trials=trials, seed=seed, localization="ekf", workers=workers,
                       progress=False)[0] for t in TASKS}
    succ = sum(r["successes"] for r in rows.values())
    times = [r["t_air_mean"] + r["t_water_mean"] for r in rows.values() if r["successes"]]
    return {"policy": _label(policy),
            "successes": succ, **{f"{t}": rows[t]["successes"] for t in TASKS},
            "aw_time_s": round(rows["air-water"]["t_air_mean"] + rows["air-water"]["t_water_mean"], 2)
            if rows["air-water"]["successes"] else None,
            "mean_time_s": round(sum(times) / len(times), 2) if times else None}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="training run folders")
    ap.add_argument("--scenario", default="env1", help="scenario of the selection trials (default env1)")
    ap.add_argument("--trials", type=int, default=30, help="trials per task and snapshot (default 30)")
    ap.add_argument("--seed", type=int, default=1, help="evaluation seed (default 1; Table I uses 0)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--last", type=int, default=0, help="only the last N snapshots of each run (default all)")
    ap.add_argument("--suite", choices=("validation",), help="select on this generated suite instead of --scenario")
    ap.add_argument("--trials-per-scenario", type=int, default=1, help="with --suite (default 1)")
    ap.add_argument("--with-scenario", metavar="NAME",
                    help="with --suite: add this training scenario's --trials trials per task to the score "
                         "(env1: the bundled policies train there, and Table I asks for it)")
    ap.add_argument("--cache", type=Path, help="a JSON file of earlier results, keyed by the snapshot's sha256 and "
                    "the selection's settings: a snapshot already evaluated the same way is not flown again")
    ap.add_argument("--json", type=Path, help="write every snapshot's result and the chosen one here")
    ap.add_argument("--install", metavar="NAME", help="install the best as huauv_stack/bundled/NAME")
    ap.add_argument("--install-dir", type=Path, default=BUNDLED, help="where --install puts NAME (default the bundle)")
    args = ap.parse_args()
    results = []
    cache = json.loads(args.cache.read_text()) if args.cache and args.cache.exists() else {}
    files: list[Path] = []
    if args.suite:
        import tempfile

        from huauv_stack.learn.evaluation import write_suite_scenarios

        files = write_suite_scenarios(args.suite, Path(tempfile.mkdtemp(prefix="huauv-select-")))
    def measured(snap: Path, run: Path, suite_name: str | None, scenario: str, trials: int) -> dict:
        key = "|".join([sha256_file(snap), suite_name or scenario, str(trials), str(args.seed)])
        if key in cache:
            r = {**cache[key], "policy": _label(snap.resolve()), "run": str(run)}
            print(json.dumps(r), "(cached)", flush=True)
            return r
        if suite_name:
            r = evaluate_suite(snap.resolve(), suite_name, files, trials, args.seed, args.workers)
        else:
            r = evaluate(snap.resolve(), scenario, trials, args.seed, args.workers)
        r["run"] = str(run)
        if args.cache:
            cache[key] = r
            args.cache.write_text(json.dumps(cache, indent=1) + "\n")
        print(json.dumps(r), flush=True)
        return r

    for run in args.runs:
        snaps = sorted((run / "policies").glob("episode_*.npz"))
        if not snaps:
            ap.error(f"{run}: no policies/episode_*.npz snapshots (is it a huauv train run folder?)")
        for snap in snaps[-args.last:] if args.last else snaps:
            if args.suite:
                r = measured(snap, run, args.suite, "", args.trials_per_scenario)
                if args.with_scenario:
                    e = measured(snap, run, None, args.with_scenario, args.trials)
                    r = {**r, "successes": r["successes"] + e["successes"], "suite_successes": r["successes"],
                         "scenario_successes": e["successes"], "scenario_air-water": e["air-water"],
                         "scenario_water-air": e["water-air"], "scenario_aw_time_s": e["aw_time_s"]}
            else:
                r = measured(snap, run, None, args.scenario, args.trials)
            results.append(r)
    best = max(results, key=lambda r: (r["successes"], -(r["mean_time_s"] or 1e9), r["policy"]))
    # the mean time over both tasks breaks ties; the A-W time is the figure the tables report
    header = f"{'snapshot':60s} {'A-W':>4s} {'W-A':>4s} {'A-W time (s)':>13s} {'mean time (s)':>14s}"
    if args.suite and args.with_scenario:
        header += f" {args.with_scenario + ' A-W':>9s} {args.with_scenario + ' W-A':>9s} {'total':>6s}"
    lines = [header, "-" * len(header)]
    for r in results:
        mark = "  <- chosen" if r is best else ""
        extra = (f" {r['scenario_air-water']:9d} {r['scenario_water-air']:9d} {r['successes']:6d}"
                 if args.suite and args.with_scenario else "")
        lines.append(f"{r['policy']:60s} {r['air-water']:4d} {r['water-air']:4d} {str(r['aw_time_s']):>13s}"
                     f" {str(r['mean_time_s']):>14s}{extra}{mark}")
    table = "\n".join(lines)
    print(table)
    if args.json:
        args.json.write_text(json.dumps({"suite": args.suite, "scenario": None if args.suite else args.scenario,
                                         "seed": args.seed, "results": results, "chosen": best}, indent=1) + "\n")
    if args.install:
        install(best, Path(best["run"]), args, table)
    return 0


def files_of(args) -> list:
    from sim.generator import suite

    return list(suite(args.suite).seeds)


def run_config_file(run: Path, argv: list[str]) -> Path:
    """The --config file a run read: relative to the folder its command ran in (the run folder
    less its relative --out), else to this checkout; SystemExit naming both if neither has it."""
    given = Path(argv[argv.index("--config") + 1])
    out = Path(argv[argv.index("--out") + 1]) if "--out" in argv else None
    places = [ROOT]
    parts = run.resolve().parts
    if out is not None and not out.is_absolute() and parts[len(parts) - len(out.parts):] == out.parts:
        places.insert(0, Path(*parts[:len(parts) - len(out.parts)]))
    for base in places:
        if (base / given).is_file():  # an absolute `given` stays itself
            return base / given
    raise SystemExit(f"--install: the run's --config {given} is in none of {', '.join(map(str, places))}; "
                     "nothing was installed")


def install(best: dict, run: Path, args, table: str) -> None:
    meta = json.loads((run / "config.json").read_text())
    argv = meta.get("argv") or []
    src = run_config_file(run, argv) if "--config" in argv else None  # before anything is copied
    dest = args.install_dir.resolve() / args.install
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(ROOT / best["policy"], dest / "policy.npz")
    shutil.copyfile(run / "config.json", dest / "run_config.json")
    shutil.copyfile(run / "progress.csv", dest / "progress.csv")
    if argv:
        argv = ["huauv", *argv[1:]]
        if src is not None:
            i = argv.index("--config") + 1
            if not (dest / "train.toml").exists() or not src.samefile(dest / "train.toml"):
                shutil.copyfile(src, dest / "train.toml")  # a run trained from the installed file keeps it
            toml = (dest / "train.toml").resolve()
            argv[i] = str(toml.relative_to(ROOT) if toml.is_relative_to(ROOT) else toml)
        (dest / "COMMAND").write_text(" ".join(argv) + "\n")
    where = [] if args.install_dir.resolve() == BUNDLED else ["--install-dir", str(args.install_dir)]
    where_from = (["--suite", args.suite, "--trials-per-scenario", str(args.trials_per_scenario)] if args.suite
                  else ["--scenario", args.scenario, "--trials", str(args.trials)])
    if args.suite and args.with_scenario:
        where_from += ["--with-scenario", args.with_scenario, "--trials", str(args.trials)]
    cmd = " ".join(["python benchmarks/select_checkpoint.py", *map(str, args.runs), *where_from,
                    "--seed", str(args.seed),
                    *(["--last", str(args.last)] if args.last else []), "--install", args.install, *where])
    what = (f"the {args.suite} suite ({len(files_of(args))} scenarios x both tasks, {args.trials_per_scenario} trial "
            "each; env2 and the test suite are never looked at)"
            + (f" plus {args.with_scenario}, {args.trials} trials per task (score: the sum)"
               if args.with_scenario else "")
            if args.suite
            else f"{args.scenario} only, {args.trials} trials per task")
    (dest / "SELECTION.md").write_text(
        f"# How this policy was chosen\n\n```sh\n{cmd}\n```\n\n{what}, evaluation seed {args.seed} "
        f"(the tables use seed 0), EKF in the loop:\n\n```\n{table}\n```\n")
    print(f"installed {best['policy']} as {args.install} in {dest.parent}")


if __name__ == "__main__":
    raise SystemExit(main())
