"""How fast a run's critic grows: the actor's mean Q (-actor_loss of progress.csv) at every
EVERY-th episode, for each run folder given, beside the bound no return can exceed
(100 / (1 - gamma) for the binary reward) and the rolling training success at episode UPTO.
Used for the -paper MLP probe (docs/results_paper.md).

    .venv/bin/python benchmarks/critic_growth.py RUN [RUN ...] [--every 50] [--upto 350]
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path


def mean_q(run: Path) -> dict[int, float]:
    """{episode: the actor's mean Q} of the episodes with a logged actor loss."""
    with open(run / "progress.csv", newline="") as f:
        return {int(r["episode"]): -float(r["actor_loss"]) for r in csv.DictReader(f) if r.get("actor_loss")}


def success_at(run: Path, episode: int) -> str:
    """The rolling (100-episode) training success at `episode`, '-' where the run is shorter."""
    with open(run / "progress.csv", newline="") as f:
        rate = {int(r["episode"]): float(r["success_rate"]) for r in csv.DictReader(f)}
    return f"{100 * rate[episode]:.0f} %" if episode in rate else "-"


def near(q: dict[int, float], episode: int) -> str:
    """Q at the logged episode nearest to `episode` (actor losses are not logged every episode)."""
    best = min(q, key=lambda e: abs(e - episode))
    return f"{q[best]:,.0f}" if abs(best - episode) <= 5 else "-"


def critics(cfg: dict) -> int:
    """The Q networks of the run's agent: sac-mlp's n_critics; ddpg-mlp one; the LSTM agents two."""
    if "n_critics" in cfg["config"]:
        return int(cfg["config"]["n_critics"])
    return 1 if cfg["algo"] == "ddpg-mlp" else 2


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--every", type=int, default=50)
    p.add_argument("--upto", type=int, default=350)
    a = p.parse_args(argv)
    episodes = list(range(a.every, a.upto + 1, a.every))
    print("| run | algo | critics | tau | precision | " + " | ".join(f"ep {e}" for e in episodes)
          + f" | bound | training success at ep {a.upto} |")
    print("| --- " * (7 + len(episodes)) + "|")
    for run in a.runs:
        cfg_file = run / ("run_config.json" if (run / "run_config.json").exists() else "config.json")
        cfg = json.loads(cfg_file.read_text())
        q = mean_q(run)
        bound = 100.0 / (1.0 - cfg["config"]["gamma"])
        head = [run.name, cfg["algo"], str(critics(cfg)), f"{cfg['config']['tau']:g}", str(cfg.get("train_precision"))]
        print("| " + " | ".join(head + [near(q, e) for e in episodes] + [f"{bound:,.0f}", success_at(run, a.upto)])
              + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
