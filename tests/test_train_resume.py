"""Determinism (same seed twice, same result) and kill -9 then --resume: the episode count,
the buffer and everything learned continue as if the run had never stopped."""

import csv
import os
import signal
import subprocess
import sys
import time

import pytest
import torch

from huauv_stack.learn.agents import ALGOS
from huauv_stack.learn.agents.common import torch_load
from huauv_stack.learn.trainer import RunSpec, train

torch.set_num_threads(1)

ENV = {"scenario": "env1", "task": "air-water", "mode": "train", "max_steps": 15}
CFG = {"start_steps": 30, "batch_size": 16, "buffer_size": 3000}
TIMING = ("steps_per_s", "wall_s")


def progress(out):
    with open(out / "progress.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k not in TIMING} for r in csv.DictReader(f)]


def assert_same_learner(a, b):
    """Two checkpoints hold the same episode count, buffer, networks, optimisers and RNGs."""
    assert a["episode"] == b["episode"] and a["global_step"] == b["global_step"]
    for k, v in a["buffer"].items():
        assert torch.equal(v, b["buffer"][k]) if isinstance(v, torch.Tensor) else v == b["buffer"][k], k
    for name, sd in a["agent"]["nets"].items():
        for k, v in sd.items():
            assert torch.equal(v, b["agent"]["nets"][name][k]), (name, k)
    assert a["agent"]["rng"]["numpy"] == b["agent"]["rng"]["numpy"]
    assert torch.equal(a["agent"]["gen"], b["agent"]["gen"])
    assert a["agent"]["n_updates"] == b["agent"]["n_updates"]


def spec(algo, seed, episodes=5):
    return RunSpec(algo=algo, seed=seed, episodes=episodes, env_kwargs=ENV, config=CFG, checkpoint_every=100)


@pytest.mark.parametrize("algo", ALGOS)
def test_same_seed_same_result(tmp_path, algo):
    r1 = train(spec(algo, 7), tmp_path / "a", progress=False, tensorboard=False)
    r2 = train(spec(algo, 7), tmp_path / "b", progress=False, tensorboard=False)
    assert r1["global_step"] == r2["global_step"] > CFG["start_steps"]  # some learning happened
    assert progress(tmp_path / "a") == progress(tmp_path / "b")
    assert_same_learner(torch_load(tmp_path / "a" / "checkpoint.pt"), torch_load(tmp_path / "b" / "checkpoint.pt"))
    train(spec(algo, 8), tmp_path / "c", progress=False, tensorboard=False)
    assert progress(tmp_path / "c") != progress(tmp_path / "a")


def cli(out, *extra):
    return [sys.executable, "-m", "huauv_stack.cli", "train", "--algo", "td3-lstm", "--episodes", "30",
            "--out", str(out), "--seed", "1", "--checkpoint-every", "5", "--config", str(out.parent / "c.toml"),
            "--no-progress", *extra]


def test_kill_9_then_resume_continues_with_nothing_lost(tmp_path):
    (tmp_path / "c.toml").write_text(
        "start_steps = 30\nbatch_size = 16\nbuffer_size = 3000\n[env]\nmax_steps = 15\n"
    )
    out = tmp_path / "killed"
    proc = subprocess.Popen(cli(out), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 90
    n = 0
    while time.time() < deadline and proc.poll() is None:
        try:
            n = len(progress(out))
        except (FileNotFoundError, KeyError):
            n = 0
        if n >= 8:  # past the checkpoint at 5, before the one at 10
            break
        time.sleep(0.02)
    assert proc.poll() is None, f"run ended before the kill: {proc.stderr.read().decode()[-2000:]}"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    ck = torch_load(out / "checkpoint.pt")  # the atomic checkpoint survived the kill whole
    killed_at = len(progress(out))
    assert ck["episode"] in (5, 10) and killed_at >= ck["episode"]
    assert ck["buffer"]["size"] == ck["global_step"] == sum(int(r["length"]) for r in progress(out)[: ck["episode"]])

    r = subprocess.run(cli(out, "--resume"), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    rows = progress(out)
    assert [int(x["episode"]) for x in rows] == list(range(1, 31))  # each episode exactly once
    final = torch_load(out / "checkpoint.pt")
    assert final["episode"] == 30 and final["buffer"]["size"] == final["global_step"] == sum(
        int(x["length"]) for x in rows
    )

    ref = tmp_path / "uninterrupted"
    r = subprocess.run(cli(ref), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert rows == progress(ref)
    assert_same_learner(final, torch_load(ref / "checkpoint.pt"))


def test_resume_keeps_the_saved_runs_tensorboard_and_threads(tmp_path):
    (tmp_path / "c.toml").write_text("start_steps = 30\nbatch_size = 16\nbuffer_size = 3000\n[env]\nmax_steps = 15\n")
    out = tmp_path / "quiet"
    base = [sys.executable, "-m", "huauv_stack.cli", "train", "--algo", "td3-lstm", "--episodes", "6", "--out",
            str(out), "--seed", "1", "--checkpoint-every", "3", "--config", str(tmp_path / "c.toml"), "--no-progress"]
    r = subprocess.run([*base, "--no-tensorboard"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert not (out / "tb").exists()
    # resumed without the flag: a run made without events gets none from its checkpoint on either
    r = subprocess.run([sys.executable, "-m", "huauv_stack.cli", "train", "--out", str(out), "--resume",
                        "--no-progress"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert not (out / "tb").exists()
    r = subprocess.run([sys.executable, "-m", "huauv_stack.cli", "train", "--out", str(out), "--resume",
                        "--threads", "2"], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "--threads 2 differs from the saved run's 1" in r.stderr
