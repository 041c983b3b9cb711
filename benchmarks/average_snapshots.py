"""The element-wise mean of a run's last snapshots, as one policy file (issue 16, session 27).

A behaviour-cloned student's weights go on moving under the RL term to the end of its run, and a
property like the commitment at a tie of sides (benchmarks/tie_commitment.py) moves with them
from one snapshot to the next. Averaging the weights of the last K snapshots of one run (they
share an initialisation and a trajectory, so their mean is a policy near all of them) is a way to
ship the middle of that wander instead of wherever the run happened to stop.

    .venv/bin/python benchmarks/average_snapshots.py RUN --last 3 --out DIR

writes DIR/policies/episode_NNNNN.npz (NNNNN the last snapshot's episode, so select_checkpoint.py
--last 1 scores it as a run's last snapshot) and DIR/config.json (the run's). The file's meta is
the last snapshot's, with `averaged_from` naming every snapshot in the mean. Snapshots of
different architectures or runs are refused.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from huauv_stack.companion.policy import read_policy_file  # noqa: E402


def average(paths: list[Path]) -> tuple[dict[str, np.ndarray], dict]:
    """(mean parameters, meta) over policy files of one architecture; meta is the last file's."""
    if not paths:
        raise ValueError("no snapshots to average")
    snaps = [read_policy_file(p) for p in paths]
    params0, meta0 = snaps[0]
    shapes0 = {k: v.shape for k, v in params0.items()}
    for p, (params, meta) in zip(paths[1:], snaps[1:], strict=True):
        shapes = {k: v.shape for k, v in params.items()}
        if shapes != shapes0:
            raise ValueError(f"{p}: parameters {sorted(shapes.items())} differ from {paths[0]}'s")
        for key in ("algo", "arch", "obs_offset", "obs_scale", "stochastic", "window"):
            if meta.get(key) != meta0.get(key):
                raise ValueError(f"{p}: meta {key!r} {meta.get(key)!r} differs from {paths[0]}'s {meta0.get(key)!r}")
        if meta.get("run", {}).get("seed") != meta0.get("run", {}).get("seed"):
            raise ValueError(f"{p}: from another run (seed {meta.get('run', {}).get('seed')}) than {paths[0]}")
    mean = {k: np.mean([s[0][k].astype(np.float64) for s in snaps], axis=0).astype(np.float32) for k in params0}
    meta = dict(snaps[-1][1])
    meta.pop("format", None)
    meta["averaged_from"] = [str(p) for p in paths]
    return mean, meta


def main() -> int:
    from huauv_stack.learn.agents.common import save_policy

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, help="a huauv train run folder (RUN/policies/episode_*.npz)")
    ap.add_argument("--last", type=int, required=True, help="how many of the last snapshots to average")
    ap.add_argument("--out", type=Path, required=True, help="folder for policies/episode_NNNNN.npz and config.json")
    args = ap.parse_args()
    snaps = sorted((args.run / "policies").glob("episode_*.npz"))
    if args.last < 1 or len(snaps) < args.last:
        ap.error(f"--last {args.last}: {args.run} has {len(snaps)} snapshots")
    chosen = snaps[-args.last:]
    try:
        params, meta = average(chosen)
    except ValueError as err:
        ap.error(str(err))
    (args.out / "policies").mkdir(parents=True, exist_ok=True)
    dest = args.out / "policies" / chosen[-1].name
    save_policy(dest, params, meta)
    shutil.copyfile(args.run / "config.json", args.out / "config.json")
    print(f"wrote {dest}: the mean of {', '.join(p.name for p in chosen)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
