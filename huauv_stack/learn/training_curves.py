"""Learning curves from a training run's progress.csv (written by huauv_stack/learn/trainer.py;
the bundled policies ship theirs): `huauv plot-training RUN...`.

Per run, against the episode: the rolling success rate (share of the last 100 training episodes
that reached at least one goal; training draws a new goal on arrival), the rolling mean episode
reward, and the wall time. A bundled policy's SELECTION.md names the snapshot that was shipped;
its episode is marked on each curve.
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from huauv_stack.companion.loader import BUNDLED_DIR
from huauv_stack.errors import UserError

PROGRESS_FILE = "progress.csv"  # = huauv_stack.learn.trainer.PROGRESS (no torch import here)
SELECTION_FILE = "SELECTION.md"
NEEDED = ("episode", "global_step", "success_rate", "reward_mean", "wall_s")
_CHOSEN = re.compile(r"episode_(\d+)\.npz\s.*<- chosen")


@dataclass(frozen=True)
class Curve:
    """One run's curves, one entry per training episode."""

    name: str
    source: Path
    episode: np.ndarray
    global_step: np.ndarray
    success_rate: np.ndarray  # rolling over the last 100 episodes, 0..1
    reward_mean: np.ndarray  # rolling over the last 100 episodes
    wall_s: np.ndarray
    chosen_episode: int | None  # the shipped snapshot's episode (SELECTION.md), if known

    def at(self, episode: int) -> dict:
        """The row of episode `episode` (the last one at or before it)."""
        i = int(np.searchsorted(self.episode, episode, side="right")) - 1
        if i < 0:
            raise ValueError(f"{self.source}: no episode <= {episode}")
        return {"episode": int(self.episode[i]), "global_step": int(self.global_step[i]),
                "success_rate": float(self.success_rate[i]), "reward_mean": float(self.reward_mean[i]),
                "wall_s": float(self.wall_s[i])}


def resolve_run(spec: str) -> tuple[str, Path]:
    """(label, progress.csv) for bundled:NAME, a run folder or a progress.csv path."""
    if spec.startswith("bundled:"):
        name = spec.split(":", 1)[1]
        path = BUNDLED_DIR / name / PROGRESS_FILE
        if not path.is_file():
            have = sorted(p.parent.name for p in BUNDLED_DIR.glob(f"*/{PROGRESS_FILE}"))
            raise UserError(f"{spec}: no bundled run {name!r} with {PROGRESS_FILE} (bundled: {', '.join(have)})")
        return spec, path
    p = Path(spec)
    if p.is_dir():
        if not (p / PROGRESS_FILE).is_file():
            raise UserError(f"{spec}: folder without {PROGRESS_FILE} (give a training run folder)")
        return p.name or spec, p / PROGRESS_FILE
    if not p.exists():
        raise UserError(f"{spec}: no such file or folder (give bundled:NAME, a run folder or a {PROGRESS_FILE})")
    if p.suffix != ".csv":
        raise UserError(f"{spec}: not a {PROGRESS_FILE} (give bundled:NAME, a run folder or a .csv)")
    return p.parent.name or spec, p


def chosen_episode(run_dir: Path) -> int | None:
    sel = run_dir / SELECTION_FILE
    if not sel.is_file():
        return None
    m = _CHOSEN.search(sel.read_text())
    return int(m.group(1)) if m else None


def read_curve(spec: str) -> Curve:
    name, path = resolve_run(spec)
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in NEEDED if c not in (reader.fieldnames or ())]
        if missing:
            raise UserError(f"{path}: not a training progress.csv (no column {', '.join(missing)})")
        rows = list(reader)
    if not rows:
        raise UserError(f"{path}: no episodes yet")
    try:
        cols = {c: np.array([float(r[c]) for r in rows]) for c in NEEDED}
    except (TypeError, ValueError):
        raise UserError(f"{path}: a row of {', '.join(NEEDED)} is not numeric") from None
    return Curve(name, path, cols["episode"].astype(int), cols["global_step"].astype(int), cols["success_rate"],
                 cols["reward_mean"], cols["wall_s"], chosen_episode(path.parent))


def plot_curves(curves: list[Curve], path: Path, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_s, ax_r, ax_w) = plt.subplots(1, 3, figsize=(15, 4.2))
    for i, c in enumerate(curves):
        col = f"C{i % 10}"
        ax_s.plot(c.episode, 100.0 * c.success_rate, color=col, lw=1.4, label=c.name)
        ax_r.plot(c.episode, c.reward_mean, color=col, lw=1.4, label=c.name)
        ax_w.plot(c.episode, c.wall_s / 60.0, color=col, lw=1.4, label=c.name)
        if c.chosen_episode is not None and c.episode[0] <= c.chosen_episode <= c.episode[-1]:
            row = c.at(c.chosen_episode)
            kw = dict(color=col, marker="o", ms=8, mfc="none", mew=2, ls="none")
            ax_s.plot(row["episode"], 100.0 * row["success_rate"], **kw,
                      label=f"{c.name}: shipped snapshot, episode {row['episode']}")
            ax_r.plot(row["episode"], row["reward_mean"], **kw)
            ax_w.plot(row["episode"], row["wall_s"] / 60.0, **kw)
    ax_s.set_ylabel("training success, last 100 episodes (%)")
    ax_s.set_ylim(-2, 102)
    ax_r.set_ylabel("mean episode reward, last 100 episodes")
    ax_w.set_ylabel("wall time of the training loop (min)")
    for ax in (ax_s, ax_r, ax_w):
        ax.set_xlabel("training episode")
        ax.grid(alpha=0.3)
    ax_s.legend(fontsize=7, loc="lower right")
    fig.suptitle(title or "learning curves (progress.csv)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
