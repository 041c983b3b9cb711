"""How closely a policy copies the demonstrator on a training run's labelled states.

    .venv/bin/python benchmarks/imitation_fit.py RUN [POLICY] [--episodes 150]

Replays --episodes episodes of RUN's labelled buffer (the demonstrator's own episodes and the
learner's DAgger-labelled ones, from RUN/checkpoint.pt) through POLICY (default RUN/policy.npz),
each from its start. It prints the squared action error per dimension (forward, vertical,
yaw), and the error on the states where the demonstrator stops (forward label < -0.9), which
is where a blurred copy flies into obstacles.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from huauv_stack.companion.policy import load_policy  # noqa: E402
from huauv_stack.learn.agents.common import ReplayBuffer, torch_load  # noqa: E402
from huauv_stack.learn.trainer import CHECKPOINT, DEMO_EPISODE_BASE  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("policy", nargs="?", type=Path)
    ap.add_argument("--episodes", type=int, default=150)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    ck = torch_load(args.run / CHECKPOINT)
    if "labelled" not in ck:
        ap.error(f"{args.run}: the run has no labelled buffer (no [imitation] table)")
    lab = ReplayBuffer(int(ck["labelled"]["capacity"]), 26, 3)
    lab.load_state_dict(ck["labelled"])
    policy = load_policy(args.policy or args.run)
    n = len(lab)
    obs, label, ep, step = lab.obs[:n], lab.act[:n], lab.episode[:n], lab.step[:n]
    rng = np.random.default_rng(args.seed)
    episodes = np.unique(ep)
    chosen = rng.choice(episodes, min(args.episodes, len(episodes)), replace=False)
    pred, lab_rows, demo = [], [], []
    for e in chosen:
        idx = np.where(ep == e)[0]
        idx = idx[np.argsort(step[idx])]
        policy.reset()
        for i in idx:
            pred.append(policy.act(obs[i]))
            lab_rows.append(label[i])
            demo.append(e >= DEMO_EPISODE_BASE)
    a, y = np.array(pred), np.array(lab_rows)
    stop = y[:, 0] < -0.9
    out = {
        "states": len(a),
        "demonstration_fraction": round(float(np.mean(demo)), 3),
        "mse_forward_vertical_yaw": np.round(((a - y) ** 2).mean(0), 4).tolist(),
        "stop_states": int(stop.sum()),
        "stop_forward_mean_label": round(float(y[stop, 0].mean()), 3) if stop.any() else None,
        "stop_forward_mean_policy": round(float(a[stop, 0].mean()), 3) if stop.any() else None,
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
