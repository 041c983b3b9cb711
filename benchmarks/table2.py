"""Reproduce the paper's Table II and write docs/results_table2.md from what the commands print.

    .venv/bin/python benchmarks/table2.py [--method students|paper] [--trials 100] [--workers 2]
        [--rerun] [--any-commit]

The LSTM agents, each trained three ways and all evaluated in env2 (EKF in the loop, 100 trials
per row, evaluation seed 0):
- Env1: the students of bba-glide-late that were bundled until session 14 (trained in env1 and
  procedural scenarios, never env2), kept in benchmarks/table2/NAME-env1/ so that the table
  compares one teacher's students (the bundled ones are now bba-glide-wide's: docs/agents.md);
- Both: that Env1 policy's training command (rerun where its run folder is gone), trained on
  in env2 (`huauv train --init`), as in the paper
  ("500 more episodes in the second environment");
- Env2: trained in env2 only, from scratch.
The Env1, Both and Env2 policies live in benchmarks/table2/NAME/, each with its COMMAND, train.toml,
run_config.json, progress.csv and SELECTION.md (how its snapshot was chosen).

`--method paper` makes the same table for the paper's own method (issue 16, item 1: pure RL, binary
reward, 1500 episodes) into docs/results_table2_paper.md: Env1 is `bundled:ALGO-paper`, Both its
training command run again and trained on in env2 for 500 episodes, Env2 the same recipe in env2
only for 1500 (benchmarks/table2/ALGO-paper-both/ and ALGO-paper-env2/). A row whose policy is not
trained yet is shown as such.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HUAUV = [sys.executable, "-m", "huauv_stack.cli"]
OUT = ROOT / "out" / "table2"
POLICIES = ROOT / "benchmarks" / "table2"
PAPER_TABLE_I_ROWS = ROOT / "docs" / "results_paper" / "ekf"  # benchmarks/paper_method.py's rows

# (task, algo, trained in): (t_air, t_water, success), from the paper's Table II
PAPER = {
    ("air-water", "td3-lstm", "Env1"): ("61.94 +- 45.29", "8.44 +- 9.09", 73),
    ("air-water", "sac-lstm", "Env1"): ("14.89 +- 1.12", "18.48 +- 6.24", 94),
    ("air-water", "td3-lstm", "Both"): ("14.14 +- 3.77", "8.69 +- 3.17", 99),
    ("air-water", "sac-lstm", "Both"): ("16.82 +- 2.12", "14.92 +- 3.60", 100),
    ("air-water", "td3-lstm", "Env2"): ("23.17 +- 31.12", "32.53 +- 60.28", 21),
    ("air-water", "sac-lstm", "Env2"): ("19.98 +- 15.99", "49.61 +- 27.86", 87),
    ("water-air", "td3-lstm", "Env1"): ("8.54 +- 4.44", "4.27 +- 0.47", 8),
    ("water-air", "sac-lstm", "Env1"): ("15.43 +- 13.39", "6.60 +- 1.75", 10),
    ("water-air", "td3-lstm", "Both"): ("25.09 +- 38.86", "4.62 +- 0.51", 34),
    ("water-air", "sac-lstm", "Both"): ("33.41 +- 11.82", "11.40 +- 2.38", 83),
    ("water-air", "td3-lstm", "Env2"): ("-", "-", 0),
    ("water-air", "sac-lstm", "Env2"): ("3.73 +- 2.97", "30.47 +- 9.47", 1),
}
TRAINED = {"Env1": "benchmarks/table2/{algo}-env1/policy.npz", "Both": "benchmarks/table2/{algo}-both/policy.npz",
           "Env2": "benchmarks/table2/{algo}-env2/policy.npz"}
TRAINED_PAPER = {"Env1": "bundled:{algo}-paper", "Both": "benchmarks/table2/{algo}-paper-both/policy.npz",
                 "Env2": "benchmarks/table2/{algo}-paper-env2/policy.npz"}

STUDENTS_TEXT = [
    "Env1: the students of `bba-glide-late` that were bundled until session 14, which never saw",
    "env2 (benchmarks/table2/NAME-env1/; the bundled policies are now the students of",
    "`bba-glide-squeeze`, docs/agents.md, and their env2 rows are in [results.md](results.md)).",
    "The whole table is one teacher's: Both and Env2 were taught by `bba-glide-late` too.",
    "Both: the Env1 policy's training command run again (same recipe and seed; the shipped run",
    "folder was not kept, and a rerun",
    "on another CPU is not bit-identical: docs/agents.md), then continued in env2 (`huauv train",
    "--init`, from the run's end). Env2: trained in env2 only. The recipes (the same imitation",
    "recipe, with bba-glide-late, docs/agents.md) are in each policy's train.toml.",
    "Both and Env2 have, by construction, seen env2 in training: they measure",
    "how much training in the test scenario adds, not generalization.",
    "The same table for the paper's own method (pure RL, binary reward, no teacher):",
    "[results_table2_paper.md](results_table2_paper.md).",
]
PAPER_TEXT = [
    "The paper's own method (issue 16, item 1; docs/results_paper.md): pure RL from scratch, the",
    "binary reward, one gradient step per env step, training goals within 3 m (the -paper train.toml).",
    "Env1: `bundled:ALGO-paper`, trained 1500 episodes in env1. Both: the Env1 policy's run, then 500",
    "more episodes in env2 (`huauv train --init`, from the run's end), as the paper's \"500 more",
    "episodes in the second environment\": for sac-lstm the shipped run itself (seed 2); for td3-lstm",
    "its command run again (same recipe and seed; the shipped run folder was not kept, and a rerun",
    "at another commit is not bit-identical: docs/agents.md, \"Table II for the paper's method\"). Env2: the",
    "same recipe in env2 only, 1500 episodes. Both and Env2 are chosen as the Env1 policy was, among",
    "their last snapshots in their own training scenario (env2), at evaluation seed 1",
    "(SELECTION.md beside each). Both and Env2 have seen env2 in training: they measure how much",
    "training in the test scenario adds, not generalization. A row marked (no policy) is not",
    "trained yet.",
]
@dataclass(frozen=True)
class Method:
    """How one page of the table is made."""

    policies: dict[str, str]  # trained-in -> policy spec, with {algo}
    cache: Path  # where each row's JSON and plot are kept
    page: str  # docs/PAGE
    text: list[str]  # the page's explanation
    run_suffix: str  # its Both and Env2 policies are benchmarks/table2/ALGO{run_suffix}-both and -env2

    @property
    def plot_prefix(self) -> str:
        """Its plots are docs/results/PREFIX_*.png, PREFIX the page's name (results_PREFIX.md)."""
        return self.page.removeprefix("results_").removesuffix(".md")


METHODS = {
    "students": Method(TRAINED, OUT, "results_table2.md", STUDENTS_TEXT, ""),
    "paper": Method(TRAINED_PAPER, ROOT / "out" / "table2_paper", "results_table2_paper.md", PAPER_TEXT, "-paper"),
}


def row_file(task: str, algo: str, trained: str, method: str) -> Path:
    """Where a row's JSON is cached (its plot beside it, .png)."""
    if method == "paper" and trained == "Env1":  # the same row as Table I's env2 row: one file for both
        return PAPER_TABLE_I_ROWS / f"env2_{task}_{algo}-paper.json"
    return METHODS[method].cache / f"{task}_{algo}_{trained}.json"


def row(task: str, algo: str, trained: str, trials: int, workers: int, rerun: bool,
        any_commit: bool = False, method: str = "students") -> tuple[dict | None, str]:
    policy = METHODS[method].policies[trained].format(algo=algo)
    out = row_file(task, algo, trained, method)
    cmd = ["eval", "--policy", policy, "--scenario", "env2", "--task", task, "--trials", str(trials),
           "--workers", str(workers), "--localization", "ekf", "--json", str(out.relative_to(ROOT)),
           "--plot", str(out.with_suffix(".png").relative_to(ROOT))]
    shown = "huauv " + " ".join(cmd)
    if not policy.startswith("bundled:") and not (ROOT / policy).exists():
        return None, shown
    stale = ["no cached row"] if not out.exists() else []
    if out.exists() and not rerun:
        from huauv_stack.learn.evaluation import key_mismatch, row_key

        stale = key_mismatch(json.loads(out.read_text()),
                             row_key(policy, "env2", task, trials, 0, "ekf"), any_commit=any_commit)
    if rerun or stale:
        print(f"{task} {algo} {trained}: running ({'--rerun' if rerun else '; '.join(stale)})", flush=True)
        out.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run([*HUAUV, *cmd], cwd=ROOT, check=True, capture_output=True, text=True)
    return json.loads(out.read_text()), shown


def fmt(m, s) -> str:
    return "-" if m is None else f"{m:.2f} +- {s:.2f}"


def misses_line(short: str, algo: str, trained: str, r: dict) -> str:
    """One row's missed trials by what ended them (the row JSON's `misses`), for the page's table."""
    from huauv_stack.learn.evaluation import format_misses

    missed = r["trials"] - r["successes"]
    return f"| {short} {algo} | {trained} | {missed} | {format_misses(r.get('misses') or {})} |"


def training_line(name: str) -> str:
    d = POLICIES / name
    if not (d / "progress.csv").exists():
        return f"| {name} | (not trained) | | | |"
    with open(d / "progress.csv", newline="") as f:
        last = list(csv.DictReader(f))[-1]
    cmd = (d / "COMMAND").read_text().strip()
    return f"| {name} | `{cmd}` | {last['episode']} | {last['global_step']} | {float(last['wall_s']):.0f} |"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rerun", action="store_true")
    ap.add_argument("--any-commit", action="store_true",
                    help="reuse a cached row made at another commit (it keeps its own commit in its JSON)")
    ap.add_argument("--method", choices=tuple(METHODS), default="students",
                    help="students: the imitation recipe's (docs/results_table2.md); paper: pure RL, the "
                         "paper's method (docs/results_table2_paper.md)")
    args = ap.parse_args()
    method = METHODS[args.method]
    names = [f"{a}{method.run_suffix}-{t}" for t in ("both", "env2") for a in ("td3-lstm", "sac-lstm")]
    t0 = time.perf_counter()
    lines = ["| Test (env2) | trained in | ours t_air (s) | ours t_water (s) | ours | paper t_air (s) | "
             "paper t_water (s) | paper |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    cmds, rows = [], []
    miss_lines = ["| Test (env2) | trained in | missed | what ended them |", "| --- | --- | --- | --- |"]
    for task in ("air-water", "water-air"):
        for trained in ("Env1", "Both", "Env2"):
            for algo in ("td3-lstm", "sac-lstm"):
                r, shown = row(task, algo, trained, args.trials, args.workers, args.rerun, args.any_commit,
                               args.method)
                cmds.append(shown)
                pa, pw, ps = PAPER[(task, algo, trained)]
                short = "A-W" if task == "air-water" else "W-A"
                if r is None:
                    lines.append(f"| {short} {algo} | {trained} | (no policy) | | | {pa} | {pw} | {ps} |")
                    continue
                rows.append(r)
                miss_lines.append(misses_line(short, algo, trained, r))
                lines.append(f"| {short} {algo} | {trained} | {fmt(r['t_air_mean'], r['t_air_std'])} | "
                             f"{fmt(r['t_water_mean'], r['t_water_std'])} | {r['successes']} | {pa} | {pw} | {ps} |")
    trained_runs = [str(POLICIES / n) for n in names if (POLICIES / n / "progress.csv").exists()]
    if trained_runs:
        (ROOT / "docs" / "results").mkdir(parents=True, exist_ok=True)
        subprocess.run([*HUAUV, "plot-training", *trained_runs, "--out",
                        f"docs/results/{method.plot_prefix}_training.png",
                        "--title", "Table II policies: learning curves (progress.csv)"], cwd=ROOT, check=True)
    import shutil

    plots = []
    for task in ("air-water", "water-air"):
        for trained in ("Env1", "Both", "Env2"):
            for algo in ("td3-lstm", "sac-lstm"):
                png = row_file(task, algo, trained, args.method).with_suffix(".png")
                if png.exists():
                    (ROOT / "docs" / "results").mkdir(parents=True, exist_ok=True)
                    name = f"{method.plot_prefix}_{task}_{algo}_{trained}.png"
                    shutil.copy(png, ROOT / "docs" / "results" / name)
                    plots.append(f"![{task} {algo} trained in {trained}](results/{name})")
    page = [
        "# Results: the paper's Table II, reproduced",
        "",
        "Generated by `.venv/bin/python benchmarks/table2.py"
        f"{' --method paper' if args.method == 'paper' else ''}{' --any-commit' if args.any_commit else ''}` "
        "(it runs the commands below and writes this page). Every row is evaluated in env2, "
        f"{' or '.join(str(t) for t in sorted({r['trials'] for r in rows}))} trials, EKF in the loop, "
        "evaluation seed 0; a cached row is rerun when its key (commit, policy sha256, trials, ...) differs"
        f"{' in anything but the commit' if args.any_commit else ''}. Rows ran at commit "
        f"{', '.join(sorted({str(r.get('commit'))[:12] for r in rows}))} (each row's JSON has its commit).",
        *method.text,
        "",
        *lines,
        "",
        f"({time.perf_counter() - t0:.0f} s wall for the rows not already in {method.cache.relative_to(ROOT)})",
        "",
        "## Misses",
        "",
        "Every missed trial of each row by what ended it (docs/design.md, the row's `misses`; \"outside",
        "the ring's plane\": a contact with a structure the range sensor did not see, above or below the",
        "LIDAR ring in air, outside the sonar's cone under water). The trajectories below show where.",
        "",
        *miss_lines,
        "",
        "## Training",
        "",
        *([f"![learning curves](results/{method.plot_prefix}_training.png)", ""] if trained_runs else []),
        "| policy | command | episodes | env steps | wall (s) |",
        "| --- | --- | --- | --- | --- |",
        *[training_line(n) for n in names],
        "",
        "## Trajectories (green: success, red: collision, orange: timeout)",
        "",
        *plots,
        "",
        "## Commands",
        "",
        "```sh",
        *cmds,
        "```",
        "",
        "<details><summary>JSON per row</summary>",
        "",
        "```json",
        *[json.dumps(r) for r in rows],
        "```",
        "</details>",
        "",
    ]
    (ROOT / "docs" / method.page).write_text("\n".join(page))
    print("\n".join(lines))
    print(f"wrote {ROOT / 'docs' / method.page}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
