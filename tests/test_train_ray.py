"""`huauv train --seeds 0,1 --ray`: the seeds run as Ray tasks (a local Ray) and give the same
runs as the same seeds trained in this process; `--seeds` without Ray runs them in turn."""

import csv

import pytest
import torch

from huauv_stack.cli import main
from huauv_stack.learn.agents.common import torch_load

ray = pytest.importorskip("ray")
torch.set_num_threads(1)

TINY = "start_steps = 20\nbatch_size = 16\nbuffer_size = 2000\n[env]\nmax_steps = 10\n"


def progress(out):
    with open(out / "progress.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k not in ("steps_per_s", "wall_s")} for r in csv.DictReader(f)]


def test_seeds_as_ray_tasks_match_local_runs(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(TINY)
    common = ["train", "--algo", "sac-mlp", "--episodes", "3", "--config", str(cfg), "--no-progress",
              "--no-tensorboard", "--seeds", "0,1"]
    try:
        assert main([*common, "--out", str(tmp_path / "ray"), "--ray"]) == 0
    finally:
        ray.shutdown()
    out = capsys.readouterr().out
    assert "sac-mlp seed 0: 3 episodes" in out and "sac-mlp seed 1: 3 episodes" in out
    assert main([*common, "--out", str(tmp_path / "local")]) == 0
    for s in (0, 1):
        a, b = tmp_path / "ray" / f"seed_{s}", tmp_path / "local" / f"seed_{s}"
        assert progress(a) == progress(b) and len(progress(a)) == 3
        ca, cb = torch_load(a / "checkpoint.pt"), torch_load(b / "checkpoint.pt")
        assert ca["global_step"] == cb["global_step"] and torch.equal(ca["buffer"]["obs"], cb["buffer"]["obs"])
        for k, v in ca["agent"]["nets"]["actor"].items():
            assert torch.equal(v, cb["agent"]["nets"]["actor"][k])
    assert progress(tmp_path / "ray" / "seed_0") != progress(tmp_path / "ray" / "seed_1")
