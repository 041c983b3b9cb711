"""`huauv train` on the real env: the run folder (config.json, progress.csv, TensorBoard,
checkpoint, policy) for every algorithm, and one-line errors for bad arguments."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from huauv_stack.cli import main
from huauv_stack.companion.policy import load_policy
from huauv_stack.learn.agents import ALGOS, algo_module
from huauv_stack.learn.agents.common import torch_load

torch.set_num_threads(1)

TINY = """
start_steps = 25
batch_size = 16
buffer_size = 2000
[env]
max_steps = 12
"""


def write_config(tmp_path, text=TINY, name="tiny.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def rows(out):
    with open(out / "progress.csv", newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("algo", ALGOS)
def test_train_writes_a_complete_run_folder(tmp_path, algo, capsys):
    out = tmp_path / "run"
    rc = main(["train", "--algo", algo, "--scenario", "env1", "--episodes", "4", "--out", str(out), "--seed", "3",
               "--checkpoint-every", "2", "--config", write_config(tmp_path), "--no-progress"])
    assert rc == 0
    assert f"{algo} seed 3: 4 episodes" in capsys.readouterr().out
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["algo"] == algo and cfg["seed"] == 3 and cfg["episodes"] == 4
    assert cfg["env_id"] == "huauv/Nav-v0"
    assert cfg["env_kwargs"] == {"scenario": "env1", "task": "air-water", "mode": "train", "max_steps": 12}
    assert cfg["max_steps"] == 4 * 12 and cfg["episode_limit"] == 12
    full = {f for f in algo_module(algo).Config.__dataclass_fields__}
    assert set(cfg["config"]) == full and cfg["config"]["start_steps"] == 25 and cfg["config"]["lr"] == 1e-3
    assert len(cfg["git_commit"]) == 40 and cfg["versions"]["torch"].startswith("2.13.0")
    assert cfg["versions"]["cpu"]  # a rerun on another host can differ: the CPU is recorded
    r = rows(out)
    assert [int(x["episode"]) for x in r] == [1, 2, 3, 4]
    lengths = [int(x["length"]) for x in r]
    assert all(1 <= n <= 12 for n in lengths)
    assert [int(x["global_step"]) for x in r] == list(np.cumsum(lengths))
    ck = torch_load(out / "checkpoint.pt")
    assert ck["episode"] == 4 and ck["global_step"] == sum(lengths) == ck["buffer"]["size"]
    if sum(lengths) > 25:
        assert ck["agent"]["n_updates"] == sum(lengths) - 25
    pol = load_policy(out)
    assert pol.meta["run"]["episode"] == 4 and pol.meta["run"]["seed"] == 3
    a = pol.act(np.zeros(26, np.float32))
    assert a.shape == (3,) and np.all(np.abs(a) <= 1)
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    ea = EventAccumulator(str(out / "tb"))
    ea.Reload()
    tags = ea.Tags()["scalars"]
    assert {"episode/reward", "episode/success_rate", "episode/steps_per_s"} <= set(tags)
    assert [e.step for e in ea.Scalars("episode/reward")] == [int(x["global_step"]) for x in r]


def run_cli(argv):
    """The real console entry point in a subprocess: (rc, stdout, stderr)."""
    p = subprocess.run([sys.executable, "-m", "huauv_stack.cli", *argv], capture_output=True, text=True, timeout=120)
    return p.returncode, p.stdout, p.stderr


def one_line_error(capsys, argv, *needles):
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert "\n" not in err and "Traceback" not in err and err.startswith("huauv train: error: ")
    for n in needles:
        assert n in err, err
    return err


def test_bad_arguments_are_one_line_errors(tmp_path, capsys):
    out = str(tmp_path / "r")
    one_line_error(capsys, ["train", "--out", out], "--algo is required")
    one_line_error(capsys, ["train", "--algo", "td3-lstm", "--out", out, "--episodes", "0"], "--episodes must be >= 1")
    one_line_error(capsys, ["train", "--algo", "td3-lstm", "--out", out, "--config", str(tmp_path / "nope.toml")],
                   "nope.toml", "no such file")
    bad_key = write_config(tmp_path, "learning_rate = 0.1\n", "k.toml")
    one_line_error(capsys, ["train", "--algo", "td3-lstm", "--out", out, "--config", bad_key],
                   "k.toml", "unknown key 'learning_rate'")
    bad_type = write_config(tmp_path, "batch_size = 'many'\n", "t.toml")
    one_line_error(capsys, ["train", "--algo", "sac-mlp", "--out", out, "--config", bad_type], "batch_size", "integer")
    bad_mode = write_config(tmp_path, "mode = 'sometimes'\n", "m.toml")
    one_line_error(capsys, ["train", "--algo", "sac-lstm", "--out", out, "--config", bad_mode], "mode must be one of")
    bad_env = write_config(tmp_path, "[env]\ngravity = 3\n", "e.toml")
    one_line_error(capsys, ["train", "--algo", "ddpg-mlp", "--out", out, "--config", bad_env],
                   "unknown env option 'gravity'")
    broken = write_config(tmp_path, "x = [\n", "b.toml")
    one_line_error(capsys, ["train", "--algo", "ddpg-mlp", "--out", out, "--config", broken], "cannot parse")
    one_line_error(capsys, ["train", "--algo", "td3-lstm", "--out", out, "--scenario", "env9"], "env9")
    one_line_error(capsys, ["train", "--algo", "td3-lstm", "--out", out, "--task", "space-air"], "task.space-air")
    one_line_error(capsys, ["train", "--algo", "td3-lstm", "--out", out, "--ray"], "--ray needs --seeds")
    one_line_error(capsys, ["train", "--algo", "td3-lstm", "--out", out, "--seeds", "0,x"], "comma-separated")
    assert not (tmp_path / "r").exists()  # nothing written for a refused run


def test_existing_run_needs_resume_and_matching_arguments(tmp_path, capsys):
    out = tmp_path / "run"
    cfg = write_config(tmp_path)
    base = ["train", "--out", str(out), "--no-progress", "--no-tensorboard"]
    assert main([*base, "--algo", "ddpg-mlp", "--episodes", "2", "--config", cfg]) == 0
    capsys.readouterr()
    one_line_error(capsys, [*base, "--algo", "ddpg-mlp", "--episodes", "2", "--config", cfg],
                   "already holds a run", "--resume")
    one_line_error(capsys, [*base, "--resume", "--algo", "sac-mlp"], "--algo sac-mlp differs", "ddpg-mlp")
    one_line_error(capsys, [*base, "--resume", "--seed", "5"], "--seed 5 differs")
    other = write_config(tmp_path, TINY.replace("batch_size = 16", "batch_size = 8"), "other.toml")
    one_line_error(capsys, [*base, "--resume", "--config", other], "differs from the saved run's config")
    # a finished run resumes to a no-op with the flags alone read from config.json
    assert main([*base, "--resume"]) == 0
    assert "ddpg-mlp seed 0: 2 episodes" in capsys.readouterr().out
    assert len(rows(out)) == 2


def test_console_script_help_and_error_exit_code(tmp_path):
    rc, out, err = run_cli(["train", "--help"])
    assert rc == 0 and "--checkpoint-every" in out and "--resume" in out and "td3-lstm" in out
    rc, out, err = run_cli(["train", "--algo", "td3-lstm", "--out", str(tmp_path / "x"), "--episodes", "-3"])
    assert rc == 2 and err.strip() == "huauv train: error: --episodes must be >= 1, got -3"
