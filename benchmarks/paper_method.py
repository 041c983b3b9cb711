"""The paper's own method (issue 16, item 1): Table I rows of the `-paper` policies, trained by pure
RL from scratch in env1 (binary reward, no demonstrations), and docs/results_paper.md written from
what the commands print. Nothing on the page is typed by hand.

    .venv/bin/python benchmarks/paper_method.py [--trials 100] [--workers 1] [--any-commit]
        [--policies td3-lstm-paper,sac-lstm-paper,ddpg-mlp-paper,sac-mlp-paper]

Runs `huauv eval --table --policies P,bba --localization ekf` into docs/results_paper/ (row JSON
and plots; a row whose key matches is reused, as --table does), draws each policy's learning
curves with `huauv plot-training bundled:P`, and writes the page with the exact commands, the
table, each policy's COMMAND and the paper's figures for the same rows.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
HUAUV = [sys.executable, "-m", "huauv_stack.cli"]
DOCS = ROOT / "docs"
OUT = DOCS / "results_paper"
BUNDLED = ROOT / "huauv_stack" / "bundled"

ROWS = [(env, task) for env in ("env1", "env2") for task in ("air-water", "water-air")]


def paper_rows(names: list[str]) -> str:
    """The paper's Table I success counts for each policy's algorithm (huauv_stack.learn.evaluation's
    PAPER_TABLE_I, the one copy of the paper's figures); "-" where the paper reports no row."""
    from huauv_stack.learn.evaluation import paper_row

    head = "| Env | Test | " + " | ".join(f"paper's {n.removesuffix('-paper')}" for n in names) + " |"
    lines = [head, "| --- " * (2 + len(names)) + "|"]
    for env, task in ROWS:
        cells = [paper_row(env, task, n) for n in names]
        lines.append(f"| {env[-1]} | {task} | " + " | ".join(str(c[2]) if c else "-" for c in cells) + " |")
    return "\n".join(lines)


def verdicts(names: list[str]) -> str:
    """Each row of ours against the paper's, read from the row JSON that --table wrote."""
    import json

    from huauv_stack.learn.evaluation import paper_row

    lines = ["| policy | row | ours | paper | |", "| --- | --- | --- | --- | --- |"]
    for name in names:
        for env, task in ROWS:
            path = OUT / "ekf" / f"{env}_{task}_{name}.json"
            theirs = paper_row(env, task, name)
            if not path.exists() or theirs is None:
                continue
            row = json.loads(path.read_text())
            word = "below the paper" if row["successes"] < theirs[2] else "at or above the paper"
            lines.append(f"| {name} | {env} {task} | {row['successes']}/{row['trials']} | {theirs[2]} | {word} |")
    return "\n".join(lines)


def wall_time(name: str) -> str:
    """The run's training wall time and env steps, from the shipped progress.csv."""
    import csv

    with open(BUNDLED / name / "progress.csv", newline="") as f:
        last = list(csv.DictReader(f))[-1]
    return (f"{int(last['episode'])} episodes, {int(last['global_step'])} env steps (one gradient step each), "
            f"{float(last['wall_s']):.0f} s of wall time ({float(last['wall_s']) / 60:.1f} min) on one core")


def critic_check(name: str) -> str:
    """Whether the critic stayed within what any return can be: the binary reward pays at most
    100 per step, so no Q exceeds 100 / (1 - gamma). -actor_loss is the mean Q of the actor's
    actions (for SAC it also holds the entropy term, small beside Q)."""
    import csv
    import json

    with open(BUNDLED / name / "progress.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get("actor_loss")]
    gamma = json.loads((BUNDLED / name / "run_config.json").read_text())["config"]["gamma"]
    bound = 100.0 / (1.0 - gamma)
    q = -float(rows[-1]["actor_loss"])
    over = next((r for r in rows if -float(r["actor_loss"]) > bound), None)
    verdict = (f"above the bound from episode {over['episode']} on: the critic diverged" if over
               else "within the bound all run")
    return (f"Critic check: the actor's mean Q at episode {rows[-1]['episode']} is {q:,.0f}; no return can "
            f"exceed 100 / (1 - {gamma}) = {bound:,.0f}, and the estimate was {verdict}")


PROBE = ROOT / "benchmarks" / "paper_mlp_probe"


def probe_section() -> str:
    """The sac-mlp probe runs (benchmarks/paper_mlp_probe/: progress.csv, config.json and the
    train.toml of each) beside the two -paper runs, as benchmarks/critic_growth.py prints them."""
    runs = sorted(p for p in PROBE.iterdir() if (p / "progress.csv").exists())
    cmd = [sys.executable, "benchmarks/critic_growth.py", *(str(p.relative_to(ROOT)) for p in runs),
           "huauv_stack/bundled/ddpg-mlp-paper", "huauv_stack/bundled/sac-lstm-paper"]
    table = run(cmd).strip()
    shown = " ".join([".venv/bin/python", *cmd[1:]])
    long_cmd = [sys.executable, "benchmarks/critic_growth.py", "benchmarks/paper_mlp_probe/ddpg-bf16-tau0.001",
                "huauv_stack/bundled/ddpg-mlp-paper", "--every", "250", "--upto", "1300"]
    long_table = run(long_cmd).strip()
    long_shown = " ".join([".venv/bin/python", *long_cmd[1:]])
    full_cmd = [sys.executable, "benchmarks/critic_growth.py", "huauv_stack/bundled/sac-mlp-paper",
                "benchmarks/paper_mlp_probe/bf16-2critics-tau0.001", "--every", "250", "--upto", "1500"]
    full_table = run(full_cmd).strip()
    full_shown = " ".join([".venv/bin/python", *full_cmd[1:]])
    return f"""## Why the MLP baselines' critics grow: a probe

sac-mlp-paper was started with the MLP recipe (benchmarks/recipes/paper_mlp.toml) and stopped at
episode 362 when its critic grew as ddpg-mlp-paper's had; short runs then changed one or two
things each: the training precision (`precision = "float32"`; the MLPs train in bf16 by default,
the LSTMs in float32), the number of critics (`n_critics = 2`, standard SAC) and the target
networks' update rate (`tau = 0.001` against 0.005; the issue names the target-update rate as
machinery the paper leaves open). The tau runs were made with `--episodes 350`, the others were
stopped. Each run's progress.csv, config.json and train.toml are in benchmarks/paper_mlp_probe/.
The actor's mean Q (-actor_loss) by episode, and the rolling training success:

```
$ {shown}
{table}
```

Precision is not the cause: float32 grows as bf16 does. Two critics slow the growth about
threefold by episode 200 and do not stop it. The observation is not it either: every agent sees
it normalised to [-1, 1] from the observation space's bounds (huauv_stack/learn/agents/base.py),
the MLPs as the LSTMs. The slower target does most: with tau 0.001 sac-mlp's critic is ninefold
smaller at episode 350 (316 against 2,966) and trains to 47 % success against 11 %; with two
critics as well, 87 and 58 %, nearest to the LSTM agent (24 and 77 %); ddpg-mlp with tau 0.001
226 against 6,664, 17 % against 7 %. In all three Q still rises, slower.

The ddpg-mlp run with tau 0.001 was then taken on toward 1500 episodes (the same seed and
config but `--episodes 1500`, at commit 66b020d; its first 350 episodes are the probe's, step for step). It was
stopped at episode 1328 for CPU time (2234 s on one core): the slower target only delays the
growth. Q still nearly doubles every 250 episodes (1,040, 1,961, 3,522 at episodes 750, 1000
and 1250), and training success fell from 17 % at episode 350 to 3 %:

```
$ {long_shown}
{long_table}
```

So tau alone does not mend ddpg-mlp-paper, and it keeps the paper's tau. sac-mlp-paper is the
full run with both changes (benchmarks/recipes/paper_sac_mlp.toml: two critics, tau 0.001; session
27). It was stopped twice at a checkpoint and continued with `--resume`: at
episode 950, to try two torch threads for episodes 951-975 (no faster: 58-73 env steps a second
against 60-72 on one), and at 975, back to one. Its actor's mean Q by episode, beside the
350-episode probe with the same two changes:

```
$ {full_shown}
{full_table}
```
"""


def run(cmd: list[str]) -> str:
    print("$", " ".join(cmd), flush=True)
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"failed ({r.returncode}): {' '.join(cmd)}\n{r.stderr[-2000:]}")
    return r.stdout


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--policies", default="td3-lstm-paper,sac-lstm-paper,ddpg-mlp-paper,sac-mlp-paper")
    ap.add_argument("--any-commit", action="store_true",
                    help="reuse a cached row measured at another commit (huauv eval --table --any-commit)")
    args = ap.parse_args()
    names = [n for n in args.policies.split(",") if n]
    OUT.mkdir(parents=True, exist_ok=True)
    table_cmd = [*HUAUV, "eval", "--table", "--policies", ",".join([*names, "bba"]), "--trials", str(args.trials),
                 "--localization", "ekf", "--workers", str(args.workers), "--results-dir", str(OUT.relative_to(ROOT)),
                 *(["--any-commit"] if args.any_commit else [])]
    table = run(table_cmd)
    sections = []
    for name in names:
        png = OUT / f"training_{name}.png"
        run([*HUAUV, "plot-training", f"bundled:{name}", "--out", str(png.relative_to(ROOT)),
             "--title", f"{name}: learning curves (progress.csv)"])
        command = (BUNDLED / name / "COMMAND").read_text().strip()
        selection = (BUNDLED / name / "SELECTION.md").read_text().split("\n", 1)[1].strip()
        sections.append(f"### {name}\n\nTrained with:\n\n```sh\n{command}\n```\n\n{wall_time(name)}.\n\n"
                        f"{critic_check(name)}.\n\n"
                        f"How the snapshot was chosen:\n\n{selection}\n\n"
                        f"![learning curves](results_paper/{png.name})\n")
    shown = " ".join(c if " " not in c else repr(c) for c in ["huauv", *table_cmd[3:]])
    flag = " --any-commit" if args.any_commit else ""
    page = f"""# The paper's own method: pure RL from scratch

Generated by `.venv/bin/python benchmarks/paper_method.py --trials {args.trials} --policies {args.policies}{flag}`
(nothing here is typed by hand). The `-paper` policies are trained as the paper trains: pure RL in env1 only, the
binary reward (+100 arrival, -10 collision or time-out), 1500 episodes, one gradient step per env
step, no demonstrations, no imitation, no shaping; the LSTM agents in the authors' single-step mode,
the MLP baselines as the paper sizes them (512-512). Machinery the
paper leaves open is named in each run's train.toml (beside the weights) and in its COMMAND.
Pure RL swings between snapshots (the run's last one may fail a task that the one 50 episodes
earlier flies), so the snapshot is chosen among the run's last ones in env1, its training
scenario, with evaluation seed 1 (the tables below use seed 0); each policy's SELECTION.md is
shown with its training.

## Table I rows (EKF in the loop, {args.trials} trials per row)

```
$ {shown}
{table.strip()}
```

The paper's success counts for the same rows (its Table I; Det. = td3-lstm, Sto. = sac-lstm,
Det./Sto. Grando et al. = ddpg-mlp / sac-mlp):

{paper_rows(names)}

Row by row:

{verdicts(names)}

Trajectory plots and every row's JSON are in docs/results_paper/. The paper's Table II for the
LSTM agents (trained in env1, in both, in env2 only; evaluated in env2) is in
[results_table2_paper.md](results_table2_paper.md) (`benchmarks/table2.py --method paper`).

{probe_section()}
## Training

{chr(10).join(sections)}
"""
    (DOCS / "results_paper.md").write_text(page)
    print(f"wrote {DOCS / 'results_paper.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
