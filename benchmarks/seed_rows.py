"""Every training seed of the bundled recipe, evaluated: mean and spread over seeds (issue 16).

    # 1. select each seed's snapshot on the validation suite (writes the selection JSON):
    .venv/bin/python benchmarks/select_checkpoint.py RUNS/td3-lstm/seed_* --suite validation --last 2 \\
        --json out/select/td3-lstm.json --install td3-lstm
    # 2. evaluate every seed's best snapshot and the BBAs, print the table (and write the page):
    .venv/bin/python benchmarks/seed_rows.py out/select/*.json [--trials 30] [--bba NAMES] [--doc docs/results_seeds.md]

A selection file names its policy by the algorithm of its runs (their config.json), else by its
stem.

For every run (seed) in a selection file, the snapshot that scored best in the selection (the
validation suite, plus env1 with --with-scenario; successes, then mean mission time) flies env1
and env2, both tasks, --trials trials each, and the whole `test` suite, both tasks, one trial per
scenario and task: EKF in the loop, evaluation seed 0. The shipped seed is the one the selection
chose over all seeds (marked). env2 and the test suite are only reported here, never used for a
choice.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from huauv_stack.learn.evaluation import BBA_SPECS, run_row, run_suite, sha256_file, write_suite_scenarios  # noqa: E402

CACHE_HITS: list[str] = []  # evaluations taken from --cache in this run
CELLS = (("env1", "air-water"), ("env1", "water-air"), ("env2", "air-water"), ("env2", "water-air"))
COLS = ("env1 A-W", "env1 W-A", "env2 A-W", "env2 W-A", "test %", "env1 A-W time (s)")


def best_per_run(selection: dict) -> dict[str, dict]:
    best: dict[str, dict] = {}
    for r in selection["results"]:
        key = (r["successes"], -(r["mean_time_s"] or 1e9), r["policy"])
        cur = best.get(r["run"])
        if cur is None or key > (cur["successes"], -(cur["mean_time_s"] or 1e9), cur["policy"]):
            best[r["run"]] = r
    return best


def evaluate(policy: str, trials: int, test_files: list[Path], workers: int, cache: dict | None = None,
             cache_path: Path | None = None) -> dict:
    """The env rows and the test suite of one policy; with a cache, a policy file (by sha256) or
    a BBA (by the sha256 of its source) already evaluated with the same trials and test slice is
    not flown again."""
    # a BBA is its source: a change to its rules must not reuse the figures of the old rules
    bba_source = ROOT / "huauv_stack" / "companion" / "bba.py"
    who = sha256_file(Path(policy)) if Path(policy).exists() else f"{policy}@{sha256_file(bba_source)[:16]}"
    key = f"{who}|{trials}|{len(test_files)}"
    if cache is not None and key in cache:
        CACHE_HITS.append(key)
        return cache[key]
    out: dict = {}
    for scenario, task in CELLS:
        row, _ = run_row(policy, scenario, task, trials=trials, seed=0, localization="ekf", workers=workers,
                         progress=False)
        out[f"{scenario} {'A-W' if task == 'air-water' else 'W-A'}"] = row["successes"]
        if (scenario, task) == ("env1", "air-water"):
            out["env1 A-W time (s)"] = (round(row["t_air_mean"] + row["t_water_mean"], 2)
                                        if row["successes"] else None)
    suite = run_suite(policy, "test", test_files, localization="ekf", workers=workers, progress=False)
    out["test %"] = suite["success_pct"]
    out["test_trials"] = suite["trials"]
    if cache is not None and cache_path is not None:
        cache[key] = out
        cache_path.write_text(json.dumps(cache, indent=1) + "\n")
    return out


def selection_name(path: Path, selection: dict) -> str:
    """The policy a selection file is about: the algorithm its runs' config.json names (all
    alike), else the file's stem (a run folder that is gone leaves only the name)."""
    algos = set()
    for r in selection["results"]:
        config = ROOT / r["run"] / "config.json"  # an absolute run path stands as it is
        algos.add(json.loads(config.read_text()).get("algo") if config.is_file() else None)
    return algos.pop() if len(algos) == 1 and None not in algos else path.stem


def fmt(v) -> str:
    return "-" if v is None else (f"{v:.1f}" if isinstance(v, float) else str(v))


def spread(vals: list) -> str:
    xs = [v for v in vals if v is not None]
    if not xs:
        return "-"
    if len(xs) == 1:
        return fmt(xs[0])
    return f"{statistics.mean(xs):.1f} +- {statistics.stdev(xs):.1f}"


def bba_list(text: str) -> tuple[str, ...]:
    """--bba: comma-separated BBA names; argparse.ArgumentTypeError naming an unknown one."""
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in BBA_SPECS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"unknown BBA {', '.join(unknown) or '(none given)'}; "
                                         f"the BBAs are {', '.join(BBA_SPECS)}")
    return names


def kept_rows(page: Path, fresh: set[str]) -> dict[str, list[str]]:
    """The table lines of an earlier page, by policy, for the learned policies not in `fresh`
    (the BBAs are always flown again: they are code, and cheap to key by their source)."""
    rows: dict[str, list[str]] = {}
    for line in page.read_text().splitlines():
        if not line.startswith("| ") or line.startswith("| policy") or line.startswith("| ---"):
            continue
        name = line.split("|")[1].strip().strip("*").split(",")[0].strip()
        if name in BBA_SPECS or name in fresh:
            continue
        rows.setdefault(name, []).append(line)
    return rows


def same_settings(page: str, trials: int, test_scenarios: int) -> bool:
    """Whether an earlier page of this command was made with these --trials and test slice."""
    return f"successes out of {trials};" in page and f"suite's {test_scenarios} scenarios" in page


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("selections", nargs="+", type=Path, help="select_checkpoint.py --json files")
    ap.add_argument("--trials", type=int, default=30, help="trials per env row (default 30)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--test-scenarios", type=int, help="only the test suite's first N (a quick look)")
    ap.add_argument("--cache", type=Path, help="JSON file of earlier results (by policy sha256, trials, test slice)")
    ap.add_argument("--doc", type=Path, help="write the markdown page here")
    ap.add_argument("--bba", type=bba_list, default=BBA_SPECS, metavar="NAMES",
                    help="the BBA rows, comma-separated (default all of them; a BBA is cached by its source, "
                         "so a change to bba.py flies its rows again): the demonstrator alone costs one row "
                         f"instead of {len(BBA_SPECS)}")
    ap.add_argument("--keep-from", type=Path, metavar="PAGE",
                    help="an earlier page of this command: keep its rows of the learned policies that no "
                         "selection here names (their run folders may be gone), marked as kept")
    args = ap.parse_args()
    cache = json.loads(args.cache.read_text()) if args.cache and args.cache.exists() else ({} if args.cache else None)
    test_files = write_suite_scenarios("test", Path(tempfile.mkdtemp(prefix="huauv-seeds-")),
                                       args.test_scenarios)
    selections = {}
    for path in args.selections:
        sel = json.loads(path.read_text())
        name = selection_name(path, sel)
        if name in selections:
            ap.error(f"{path}: a second selection of {name} (first: {selections[name][0]})")
        selections[name] = (path, sel)
    fresh = set(selections)
    kept = kept_rows(args.keep_from, fresh) if args.keep_from else {}
    if kept and not same_settings(args.keep_from.read_text(), args.trials, len(test_files)):
        ap.error(f"--keep-from {args.keep_from}: its rows were made with other --trials or another test slice")
    header = f"| policy | seed run | snapshot | {' | '.join(COLS)} |"
    lines = [header, "|" + " --- |" * (3 + len(COLS))]
    t0 = time.perf_counter()
    for name in args.bba:
        r = evaluate(name, args.trials, test_files, args.workers, cache, args.cache)
        lines.append(f"| {name} | - | - | " + " | ".join(fmt(r[c]) for c in COLS) + " |")
        print(lines[-1], flush=True)
    for name in dict.fromkeys([*kept, *selections]):
        if name in kept:
            lines += kept[name]
            print("\n".join(kept[name]), flush=True)
            continue
        sel = selections[name][1]
        chosen = sel["chosen"]["policy"]
        per = []
        for run, b in sorted(best_per_run(sel).items()):
            r = evaluate(str(ROOT / b["policy"]) if not Path(b["policy"]).is_absolute() else b["policy"],
                         args.trials, test_files, args.workers, cache, args.cache)
            per.append(r)
            mark = " (shipped)" if b["policy"] == chosen else ""
            lines.append(f"| {name} | {Path(run).name}{mark} | {Path(b['policy']).stem} | "
                         + " | ".join(fmt(r[c]) for c in COLS) + " |")
            print(lines[-1], flush=True)
        lines.append(f"| **{name}, mean +- sd over {len(per)} seeds** | | | "
                     + " | ".join(spread([r[c] for r in per]) for c in COLS) + " |")
        print(lines[-1], flush=True)
    wall = time.perf_counter() - t0
    table = "\n".join(lines)
    cmd = " ".join(["python benchmarks/seed_rows.py", *map(str, args.selections), "--trials", str(args.trials),
                    *(["--bba", ",".join(args.bba)] if args.bba != BBA_SPECS else []),
                    *(["--keep-from", str(args.keep_from)] if args.keep_from else [])])
    kept_note = (f" The rows of {', '.join(kept)} were not flown again: they are kept from the page this one "
                 f"replaced ({args.keep_from}, made by this command with the same trials and test slice), whose "
                 "policies' run folders this run did not have." if kept else "")
    page = (f"# Every seed of the bundled recipe\n\nGenerated by `.venv/bin/{cmd}` in {wall:.0f} s (nothing "
            f"here is typed by hand; {len(CACHE_HITS)} of the policies' evaluations were taken from its --cache, "
            f"made by the same command earlier). EKF in the loop, evaluation seed 0. env rows: successes out of "
            f"{args.trials}; test: the `test` suite's {len(test_files)} scenarios x both tasks, one trial each "
            f"(success %). Each seed's snapshot is its best in the selection (the validation suite, plus env1 "
            f"where the selection had --with-scenario, benchmarks/select_checkpoint.py); the shipped one is the "
            f"best over all seeds there. env2 and the test suite were never used for a choice.{kept_note}\n\n{table}\n")
    if args.doc:
        args.doc.write_text(page)
        print(f"wrote {args.doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
