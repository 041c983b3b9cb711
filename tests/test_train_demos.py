"""`huauv train --demos N`: BBA demonstrations prefill the replay buffer on the real env."""

import json

import torch

from huauv_stack.cli import main
from huauv_stack.learn.agents.common import torch_load
from huauv_stack.learn.trainer import DEMO_EPISODE_BASE

torch.set_num_threads(1)

TINY = """
start_steps = 25
batch_size = 16
buffer_size = 5000
[env]
max_steps = 12
"""


def test_demos_fill_the_buffer_and_are_recorded(tmp_path):
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "run"
    rc = main(["train", "--algo", "sac-mlp", "--episodes", "1", "--out", str(out), "--config", str(cfg),
               "--demos", "2", "--no-progress", "--no-tensorboard"])
    assert rc == 0
    meta = json.loads((out / "config.json").read_text())
    assert meta["demos"] == 2
    buf = torch_load(out / "checkpoint.pt")["buffer"]
    episodes = buf["episode"].numpy()
    demo = episodes >= DEMO_EPISODE_BASE
    # two BBA episodes of at most 12 steps each, then the agent's own episode
    assert sorted(set(episodes[demo].tolist())) == [DEMO_EPISODE_BASE, DEMO_EPISODE_BASE + 1]
    assert 2 <= demo.sum() <= 24 and (~demo).sum() >= 1
    # resume with a different --demos is refused, with the reason
    assert main(["train", "--out", str(out), "--resume", "--demos", "3", "--no-progress"]) == 2


def test_negative_demos_is_a_one_line_error(tmp_path, capsys):
    assert main(["train", "--algo", "sac-mlp", "--out", str(tmp_path / "r"), "--demos", "-1"]) == 2
    assert "--demos" in capsys.readouterr().err
