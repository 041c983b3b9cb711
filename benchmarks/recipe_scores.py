"""Compare training recipes by their seeds' selection scores, summed over evaluation seeds.

    .venv/bin/python benchmarks/recipe_scores.py \\
        --recipe bundled=benchmarks/wide_teacher_probe/selection_3trials_td3-lstm.json,S2.json \\
        --recipe roomy=benchmarks/roomy_probe/selection_td3-lstm_seed1.json,R2.json --baseline bundled \\
        [--misses] [--plot docs/figures/recipe_scores_td3-lstm.png --title td3-lstm]

Each JSON is what `benchmarks/select_checkpoint.py --json` wrote for one evaluation seed (one
snapshot per training run: select with `--last 1`). A run's score is the sum of its
`successes` over the recipe's JSONs, and every JSON of a recipe must hold the same runs at
different evaluation seeds. The table gives each run's score at each evaluation seed and in
sum, the recipe's mean and sample standard deviation over its runs, and, with --baseline, each
recipe's mean less the baseline's: the probes' rule (docs/agents.md) adopts a recipe whose mean
is at least the baseline's. Why sum evaluation seeds: one teacher's validation figure moves by 8
of 240 with the evaluation seed alone, as much as the differences the rules turned on.
--misses adds each recipe's validation misses by reason and its margin (closest observed range,
arrivals inside 0.6 m), mean per snapshot, from the JSONs that record them; --plot draws each
run's sum over its recipe.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path


def read_selection(path: Path) -> tuple[int, dict[str, int]]:
    """(evaluation seed, {run folder: successes}) of one select_checkpoint --json file."""
    try:
        data = json.loads(path.read_text())
        seed, results = data["seed"], data["results"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise SystemExit(f"{path}: not a select_checkpoint.py --json file ({e})") from None
    scores: dict[str, int] = {}
    for r in results:
        if r["run"] in scores:
            raise SystemExit(f"{path}: more than one snapshot of {r['run']}; select with --last 1")
        scores[r["run"]] = int(r["successes"])
    return int(seed), scores


def recipe_table(files: list[Path]) -> tuple[list[int], dict[str, list[int]]]:
    """The evaluation seeds of a recipe's files and, per run, its score at each of them."""
    seeds, per_seed = [], []
    for f in files:
        seed, scores = read_selection(f)
        if seed in seeds:
            raise SystemExit(f"{f}: evaluation seed {seed} twice in one recipe")
        if per_seed and scores.keys() != per_seed[0].keys():
            raise SystemExit(f"{f}: runs {sorted(scores)} differ from {files[0]}'s {sorted(per_seed[0])}")
        seeds.append(seed)
        per_seed.append(scores)
    return seeds, {run: [s[run] for s in per_seed] for run in per_seed[0]}


def parse_recipe(spec: str) -> tuple[str, list[Path]]:
    name, sep, paths = spec.partition("=")
    if not sep or not name or not paths:
        raise argparse.ArgumentTypeError(f"{spec!r} is not NAME=JSON[,JSON...]")
    return name, [Path(p) for p in paths.split(",")]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--recipe", type=parse_recipe, action="append", required=True, metavar="NAME=JSON[,JSON...]",
                    help="a recipe and its selection JSONs, one per evaluation seed (repeatable)")
    ap.add_argument("--baseline", help="the recipe NAME the others are compared with")
    ap.add_argument("--plot", type=Path, metavar="PNG", help="also draw each run's sum by recipe, means marked")
    ap.add_argument("--title", default="", help="the plot's title (e.g. the agent)")
    ap.add_argument("--misses", action="store_true",
                    help="also give each recipe's validation misses by reason and its margin, per run and "
                         "evaluation seed, from the JSONs that record them (select_checkpoint.py since session 19)")
    args = ap.parse_args(argv)
    recipes = dict(args.recipe)
    if args.baseline is not None and args.baseline not in recipes:
        ap.error(f"--baseline {args.baseline!r} is none of the recipes ({', '.join(recipes)})")
    tables = {name: recipe_table(files) for name, files in recipes.items()}
    seed_sets = {tuple(sorted(seeds)) for seeds, _ in tables.values()}
    if len(seed_sets) > 1:
        ap.error(f"the recipes are scored at different evaluation seeds: {sorted(seed_sets)}")
    means = {}
    w = max(12, *(len(n) for n in tables))
    print(f"{'recipe':{w}s} {'run':56s} {'by evaluation seed':>20s} {'sum':>5s}")
    for name, (seeds, runs) in tables.items():
        for run, scores in runs.items():
            by_seed = " ".join(f"{s}:{v}" for s, v in zip(seeds, scores, strict=True))
            print(f"{name:{w}s} {run:56s} {by_seed:>20s} {sum(scores):5d}")
        sums = [sum(v) for v in runs.values()]
        means[name] = statistics.fmean(sums)
        sd = statistics.stdev(sums) if len(sums) > 1 else float("nan")
        label = f"mean +- sd over {len(sums)} runs"
        print(f"{name:{w}s} {label:56s} {'':>20s} {means[name]:5.1f} +- {sd:.1f}")
    if args.baseline is not None:
        base = means[args.baseline]
        for name, mean in means.items():
            if name != args.baseline:
                verdict = "at least the baseline" if mean >= base else "below the baseline"
                print(f"{name}: mean {mean:.1f} against {args.baseline}'s {base:.1f} ({mean - base:+.1f}): {verdict}")
    if args.misses:
        print_misses(recipes)
    if args.plot is not None:
        plot_scores(args.plot, {n: [sum(v) for v in runs.values()] for n, (_, runs) in tables.items()},
                    args.baseline, args.title, sorted(next(iter(seed_sets))))
        print(f"wrote {args.plot}")
    return 0


def recipe_margins(files: list[Path]) -> tuple[int, dict[str, float], float, float] | None:
    """(runs x seeds counted, mean misses by reason, mean closest-range median in m, mean near-pass
    arrivals) over the results of files that record them; None if none does."""
    rows = [r for f in files for r in json.loads(f.read_text())["results"] if "misses" in r]
    if not rows:
        return None
    reasons: dict[str, float] = {}
    for r in rows:
        for reason, n in r["misses"].items():
            reasons[reason] = reasons.get(reason, 0) + n / len(rows)
    closest = statistics.fmean(r["closest_range_median_m"] for r in rows)
    near = statistics.fmean(r["near_pass_arrivals"] for r in rows)
    return len(rows), dict(sorted(reasons.items(), key=lambda kv: -kv[1])), closest, near


def print_misses(recipes: dict[str, list[Path]]) -> None:
    margins = {name: recipe_margins(files) for name, files in recipes.items()}
    known = {n: m for n, m in margins.items() if m is not None}
    for name in margins.keys() - known.keys():
        print(f"{name}: no JSON records misses (selected before session 19)")
    if not known:
        return
    names = list(known)
    w = max(12, *(len(n) + 2 for n in names))
    reasons = sorted({r for _, by, _, _ in known.values() for r in by},
                     key=lambda r: -sum(known[n][1].get(r, 0) for n in names))

    def line(label: str, cells: list[str]) -> None:
        print(f"{label:78s}" + "".join(f"{c:>{w}s}" for c in cells))

    print()
    line("validation misses by reason, mean per run and evaluation seed", names)
    line("(snapshots counted)", [str(known[n][0]) for n in names])
    for reason in reasons:
        line(reason, [f"{known[n][1].get(reason, 0):.1f}" for n in names])
    line("closest observed range, median over trials (m), mean", [f"{known[n][2]:.3f}" for n in names])
    line("arrivals that came inside 0.6 m, mean", [f"{known[n][3]:.1f}" for n in names])


def plot_scores(path: Path, sums: dict[str, list[int]], baseline: str | None, title: str, seeds: list[int]) -> None:
    """Each run's sum as a point over its recipe, the recipe's mean as a bar, the baseline's as a line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(1.6 + 1.3 * len(sums), 3.6))
    for i, (name, values) in enumerate(sums.items()):
        ax.scatter([i] * len(values), values, color="C0" if name == baseline else "C1", zorder=3)
        ax.hlines(statistics.fmean(values), i - 0.3, i + 0.3, color="k", lw=2)
    if baseline is not None:
        ax.axhline(statistics.fmean(sums[baseline]), color="C0", ls="--", lw=1, label=f"{baseline} mean")
        ax.legend(loc="best", fontsize=8)  # not over the lowest run
    ax.set_xticks(range(len(sums)), list(sums), rotation=20)
    ax.set_xlim(-0.6, len(sums) - 0.4)
    ax.set_ylabel(f"successes, sum over eval. seeds {', '.join(map(str, seeds))}")
    ax.set_title(title or "recipe scores by training seed")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
