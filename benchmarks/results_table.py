"""Reproduce the paper's Table I with `huauv eval --table` and write docs/results.md from what
the commands print. Nothing in the results page is typed by hand.

    .venv/bin/python benchmarks/results_table.py [--trials 100] [--workers 2] [--rerun]
    .venv/bin/python benchmarks/results_table.py --training-only

Runs (or collects from out/eval/<localization>/) every row for both localization modes, copies
the plots into docs/results/, and writes the page with the exact commands, the tables, every
row's JSON, the paper's figures beside ours and the training figures of the bundled policies.
--training-only remakes only that last part (the learning curves and the training table) in the
page as it stands: a newly bundled policy changes it, and the 100-trial rows it leaves alone
would take hours to collect again without the out/eval cache.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HUAUV = [sys.executable, "-m", "huauv_stack.cli"]
DOCS = ROOT / "docs"
PLOTS = DOCS / "results"
BUNDLED = ROOT / "huauv_stack" / "bundled"

PAPER_ROWS = """\
| Env | Test | t_air (s) | t_water (s) | Success |
| --- | --- | --- | --- | --- |
| 1 | A-W Det. (td3-lstm) | 76.28 +- 63.20 | 12.51 +- 20.71 | 94 |
| 1 | A-W Sto. (sac-lstm) | 21.79 +- 4.57 | 25.58 +- 5.70 | 100 |
| 1 | A-W Sto. Grando et al. (sac-mlp) | 42.46 +- 62.94 | 13.13 +- 15.15 | 42 |
| 1 | A-W Det. Grando et al. (ddpg-mlp) | 13.84 +- 2.11 | 5.44 +- 1.73 | 100 |
| 1 | A-W BBA | 32.42 +- 1.79 | 21.27 +- 0.18 | 100 |
| 1 | W-A Det. (td3-lstm) | 24.66 +- 10.06 | 5.0 +- 0.71 | 83 |
| 1 | W-A Sto. (sac-lstm) | 79.73 +- 27.91 | 5.41 +- 0.34 | 100 |
| 2 | A-W Det. (td3-lstm) | 61.94 +- 45.29 | 8.44 +- 9.09 | 73 |
| 2 | A-W Sto. (sac-lstm) | 14.89 +- 1.12 | 18.48 +- 6.24 | 94 |
| 2 | A-W Sto./Det. Grando et al. (MLPs) | - | - | 0 |
| 2 | A-W BBA | 39.69 +- 21.92 | 11.32 +- 7.46 | 28 |
| 2 | W-A Det. (td3-lstm) | 8.54 +- 4.44 | 4.27 +- 0.47 | 8 |
| 2 | W-A Sto. (sac-lstm) | 15.43 +- 13.39 | 6.60 +- 1.75 | 10 |
| 2 | W-A Sto./Det. Grando et al. (MLPs) | - | - | 0 |
| 2 | W-A BBA | 34.3 +- 22.93 | 6.13 +- 17.22 | 8 |
"""


def run_table(localization: str, trials: int, workers: int, rerun: bool,
              any_commit: bool = False) -> tuple[str, str, float]:
    cmd = [*HUAUV, "eval", "--table", "--trials", str(trials), "--workers", str(workers),
           "--localization", localization, "--results-dir", "out/eval"]
    if rerun:
        cmd.append("--rerun")
    if any_commit:
        cmd.append("--any-commit")
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=True)
    shown = "huauv " + " ".join(cmd[3:])
    return shown, r.stdout, time.perf_counter() - t0


def training_rows() -> list[str]:
    """The bundled policies' training, from their progress.csv, COMMAND and SELECTION.md: the
    figures at the shipped snapshot's episode (not the run's last), and whether the wall time
    counts the demonstrations and the cloning (derived from episode 1's row)."""
    from huauv_stack.learn.training_curves import read_curve

    rows = ["| policy | command | shipped snapshot (episode) | env steps to it | training success at it "
            "(last 100 episodes) | at the run's end (episode) | loop wall to it (s) |",
            "| --- | --- | --- | --- | --- | --- | --- |"]
    notes = []
    for d in sorted(p for p in BUNDLED.iterdir() if p.is_dir()):
        prog = d / "progress.csv"
        if not prog.exists():
            continue
        c = read_curve(f"bundled:{d.name}")
        with open(prog, newline="") as f:
            first = next(csv.DictReader(f))
        cmdf = d / "COMMAND"
        cmd = cmdf.read_text().strip() if cmdf.exists() else "?"
        end = c.at(int(c.episode[-1]))
        ch = c.at(c.chosen_episode) if c.chosen_episode is not None else None
        shown = (f"{ch['episode']} | {ch['global_step']} | {ch['success_rate']:.2f} | "
                 f"{end['success_rate']:.2f} ({end['episode']}) | {ch['wall_s']:.0f}") if ch else (
                 f"not recorded | - | - | {end['success_rate']:.2f} ({end['episode']}) | {end['wall_s']:.0f}")
        rows.append(f"| bundled:{d.name} | `{cmd}` | {shown} |")
        ep1_loop_s = float(first["length"]) / max(float(first["steps_per_s"]), 1e-9)
        extra = float(first["wall_s"]) - ep1_loop_s
        verdict = ("the demonstrations and cloning are NOT in wall_s" if extra < 5
                   else f"{extra:.0f} s of demonstrations and cloning are in wall_s")
        notes.append(f"bundled:{d.name}: episode 1 wall_s {float(first['wall_s']):.1f} s, its own "
                     f"{first['length']} steps at {float(first['steps_per_s']):.0f} steps/s take "
                     f"{ep1_loop_s:.1f} s: {verdict}")
    return rows + ["", "Wall times, read from the same files: " + "; ".join(notes) + "."]


TRAINING_HEADING = "## Training of the bundled policies"


def bundled_runs() -> list[str]:
    return [f"bundled:{d.name}" for d in sorted(BUNDLED.iterdir()) if (d / "progress.csv").exists()]


def draw_training_plot() -> None:
    subprocess.run([*HUAUV, "plot-training", *bundled_runs(), "--out", str(PLOTS / "training.png"),
                    "--title", "bundled policies: learning curves (progress.csv)"], cwd=ROOT, check=True)


def training_section() -> list[str]:
    """The page's training section: the learning curves and the table, up to the next heading."""
    return [
        TRAINING_HEADING,
        "",
        "Training success is the share of the last 100 training episodes that reached at least one",
        "goal (training draws a new goal on arrival); the shipped snapshot is the one SELECTION.md",
        "chose, so its figures are read at its episode. `huauv plot-training " + " ".join(bundled_runs()) + "`:",
        "",
        "![learning curves](results/training.png)",
        "",
        *training_rows(),
        "",
    ]


def replace_training_section(page: Path) -> int:
    """Put a fresh training section (and plot) into the page in place of its old one."""
    if not page.exists():
        raise SystemExit(f"{page}: no results page to update; run without --training-only first")
    lines = page.read_text().splitlines()
    if TRAINING_HEADING not in lines:
        raise SystemExit(f"{page}: has no {TRAINING_HEADING!r} section to replace")
    start = lines.index(TRAINING_HEADING)
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
    draw_training_plot()
    page.write_text("\n".join([*lines[:start], *training_section(), *lines[end:]]) + "\n")
    print(f"wrote the training section of {page} ({len(bundled_runs())} bundled runs)")
    return 0


def targets(rows: list[dict]) -> list[str]:
    """The issue's targets (EKF rows), each with our figure and met / not met."""
    by = {(r["scenario"], r["task"], r["policy"].split(":")[-1]): r for r in rows}

    def succ(sc, task, pol):
        r = by.get((sc, task, pol))
        return r["successes"] if r else None

    lstm = ("td3-lstm", "sac-lstm")
    out = ["| target | ours | |", "| --- | --- | --- |"]
    for pol in lstm:
        for task in ("air-water", "water-air"):
            v = succ("env1", task, pol)
            out.append(f"| env1 {task} {pol} = 100 | {v} | {'met' if v == 100 else 'NOT met'} |")
    best = max((min(succ("env2", t, p) or 0 for t in ("air-water", "water-air")), p) for p in lstm)
    out.append(f"| env2: one LSTM agent >= 95 in both tasks | {best[1]}: {best[0]} (the lower of its two) | "
               f"{'met' if best[0] >= 95 else 'NOT met'} |")
    for pol in lstm:
        lo = min(succ("env2", t, pol) or 0 for t in ("air-water", "water-air"))
        out.append(f"| env2: {pol} >= 90 in both tasks | {lo} (the lower) | {'met' if lo >= 90 else 'NOT met'} |")
    for pol in lstm:
        r = by.get(("env1", "air-water", pol))
        if r and r["successes"]:
            t = r["t_air_mean"] + r["t_water_mean"]
            out.append(f"| env1 air-water mean mission time of {pol} <= 19.3 s | {t:.2f} s | "
                       f"{'met' if t <= 19.3 else 'NOT met'} |")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rerun", action="store_true")
    ap.add_argument("--any-commit", action="store_true",
                    help="reuse cached rows made by another code commit (the table names them)")
    ap.add_argument("--localization", choices=("both", "ekf", "truth"), default="both",
                    help="which localization modes get a section (default both)")
    ap.add_argument("--training-only", action="store_true",
                    help="remake only the training section of docs/results.md (runs no evaluation)")
    args = ap.parse_args()
    PLOTS.mkdir(parents=True, exist_ok=True)
    if args.training_only:
        return replace_training_section(DOCS / "results.md")
    sections = []
    all_rows = []
    for loc in ("ekf", "truth") if args.localization == "both" else (args.localization,):
        shown, out, wall = run_table(loc, args.trials, args.workers, args.rerun, args.any_commit)
        src = ROOT / "out" / "eval" / loc
        rows = []
        for f in sorted(src.glob("*.json")):
            row = json.loads(f.read_text())
            if row.get("trials") != args.trials:  # a file eval --table did not (re)make in this run
                continue
            rows.append(row)
            png = f.with_suffix(".png")
            if png.exists():
                shutil.copy(png, PLOTS / f"{loc}_{png.name}")
        if (src / "success.png").exists():
            shutil.copy(src / "success.png", PLOTS / f"{loc}_success.png")
        table = "\n".join(ln for ln in out.splitlines() if not ln.startswith("#"))
        plots = "\n".join(
            f"![{r['scenario']} {r['task']} {r['policy']}](results/{loc}_{r['scenario']}_{r['task']}_"
            f"{r['policy'].split(':')[-1]}.png)" for r in rows
        )
        from huauv_stack.learn.evaluation import PAPER_TABLE_I

        verdict = ["| row | ours | paper | |", "| --- | --- | --- | --- |"]
        for r in rows:
            key = (r["scenario"], r["task"], r["policy"].split(":")[-1])
            if key in PAPER_TABLE_I:
                theirs = PAPER_TABLE_I[key][2]
                word = "below the paper" if r["successes"] < theirs else "at or above the paper"
                verdict.append(f"| {' '.join(key)} | {r['successes']} | {theirs} | {word} |")
        all_rows += rows
        goal = ""
        if loc == "ekf":
            goal = "The issue's targets (EKF in the loop):\n\n" + "\n".join(targets(rows)) + "\n\n"
        sections.append(
            f"## Localization: {loc}\n\n```sh\n{shown}\n```\n\n({wall:.0f} s wall for the rows not "
            f"already in out/eval)\n\n```\n{table}\n```\n\n![success](results/{loc}_success.png)\n\n"
            "Against the paper, row by row:\n\n" + "\n".join(verdict) + "\n\n" + goal +
            "<details><summary>JSON per row</summary>\n\n```json\n"
            + "\n".join(json.dumps(r) for r in rows) + f"\n```\n</details>\n\n{plots}\n"
        )
    # Drawn after the rows: the plot is a tracked file, and writing it first made every row run
    # in this call record commit_modified: true.
    draw_training_plot()
    trials = sorted({r["trials"] for r in all_rows})
    seeds = sorted({r["seed"] for r in all_rows})
    commits = sorted({f"{r.get('commit') or 'unknown'}"[:12] + (" (modified tree)" if r.get("commit_modified") else "")
                      for r in all_rows})
    page = [
        "# Results: the paper's Table I, reproduced",
        "",
        "Generated by `.venv/bin/python benchmarks/results_table.py` (it runs the commands shown and",
        "writes this page; nothing here is typed by hand). "
        f"{' or '.join(map(str, trials))} trials per row, row seed {', '.join(map(str, seeds))}, code commit "
        f"{', '.join(commits)} (each row's JSON below has its commit and its policy file's sha256; `eval --table` "
        "recomputes a cached row whose key differs). Trial i of a row",
        "runs `reset(seed = 100003 * seed + i)`, which seeds its wind and sensor noise. Agents were",
        "trained on env1 only (plus procedural scenarios, never env2). The last column of each",
        "table is the paper's success count where the paper reports that row.",
        "",
        "How the learned policies were made (the same recipe for all four algorithms, in",
        "huauv_stack/bundled/*/train.toml and COMMAND, benchmarks/recipes/bundled.toml; the LSTM agents",
        "in one-step mode, bundled_single.toml): `huauv train`",
        "in env1 plus the first 200 scenarios of the generated `train` suite, never env2, three seeds",
        "per algorithm, with the `[imitation]` table of docs/agents.md. The demonstrator is",
        "`bba-glide-squeeze`, our BBA with observation-only vertical decisions and smooth speeds that",
        "flies level until within 2 m of a target far below and looks for a free way 0.75 m to",
        "each side of its course, or 0.65 m where nothing wider is free (docs/navigation.md; in",
        "sessions 14-20 it was `bba-glide-wide`, 0.75 m only, and before that `bba-glide-late`,",
        "0.65 m, whose students are Table II's Env1 rows):",
        "- 800 noisy demonstrations first;",
        "- then behaviour cloning, each label also taught for the views turned by up to two beams",
        "  (`rotation_beams = 2`; docs/agents.md, \"Squeeze and rotated views together\");",
        "- then the algorithm's own updates with a TD3+BC actor term and DAgger labels;",
        "- the seed is chosen on the `validation` suite, three trials per scenario and task, plus",
        "  env1, each seed's last snapshot (benchmarks/select_checkpoint.py --suite validation,",
        "  SELECTION.md beside each policy; docs/agents.md, \"Three trials per scenario\"); every",
        "  seed's rows, as mean and spread, and the `test` suite are in [results_seeds.md](results_seeds.md).",
        "",
        "These rows are not the paper's pure RL from scratch: they measure how well each",
        "architecture learns from the demonstrator and how it carries that to env2, which neither",
        "the demonstrations nor the training saw. The paper's own method (pure RL in env1, binary",
        "reward, 1500 episodes, one gradient step per env step) is reproduced for both LSTM agents",
        "in [results_paper.md](results_paper.md) (`bundled:td3-lstm-paper`, `bundled:sac-lstm-paper`).",
        "",
        "Other caveats:",
        "- Our env2 is built from the paper's description (walls, half walls, pipes in air and",
        "  underwater, both straight paths blocked). Its exact geometry is not published, so env2",
        "  rows compare like with like only roughly.",
        "- Our `bba` row is written from the paper's one-paragraph description and knows its",
        "  altitude, which the learned policies do not see. `bba-glide-squeeze`, the demonstrator, is",
        "  listed beside its students, and `bba-glide-wide`, `bba-glide-late` and `bba-glide`, the",
        "  demonstrators before it.",
        "",
        "The paper's Table II (trained in env1, in both, in env2 only; evaluated in env2) is in",
        "[results_table2.md](results_table2.md).",
        "",
        "## The paper's Table I (for comparison)",
        "",
        PAPER_ROWS,
        *training_section(),
        *sections,
    ]
    (DOCS / "results.md").write_text("\n".join(page) + "\n")
    print(f"wrote {DOCS / 'results.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
