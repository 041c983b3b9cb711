"""Save, then load, gives the same actions: the learner's checkpoint state (torch) and the
exported numpy Policy (what eval and the companion computer load)."""

import os

import numpy as np
import pytest
import torch

from huauv_stack.companion.policy import POLICY_FILE, load_policy
from huauv_stack.learn.agents import algo_module, make_agent
from huauv_stack.learn.agents.common import ReplayBuffer, atomic_torch_save, atomic_write_bytes, save_policy, torch_load

torch.set_num_threads(1)
D, A = 26, 3
LOW = np.array([0.0] * 20 + [-1.0] * 3 + [0.0, -np.pi, -np.pi / 2], np.float32)
HIGH = np.array([10.0] * 20 + [1.0] * 3 + [30.0, np.pi, np.pi / 2], np.float32)
VARIANTS = [("td3-lstm", "recurrent"), ("td3-lstm", "single"), ("sac-lstm", "recurrent"), ("sac-lstm", "single"),
            ("ddpg-mlp", None), ("sac-mlp", None)]


def agent_for(algo, mode, seed=0):
    mod = algo_module(algo)
    cfg = mod.Config(mode=mode, batch_size=32) if mode else mod.Config(batch_size=32)
    return make_agent(algo, D, A, cfg, max_steps=5000, seed=seed, obs_low=LOW, obs_high=HIGH)


def trajectory(n=20, seed=3):
    rng = np.random.default_rng(seed)
    return [rng.uniform(LOW, HIGH).astype(np.float32) for _ in range(n)]


def trained(algo, mode):
    agent = agent_for(algo, mode)
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(500, D, A)
    for i in range(300):
        buf.add(rng.uniform(LOW, HIGH), rng.uniform(-1, 1, A), rng.normal(), rng.uniform(LOW, HIGH), False,
                i // 30, i % 30)
    for t in range(6):
        agent.update(buf, t)
    return agent


def rollout(agent, obs_seq, explore):
    agent.reset_episode()
    return np.array([agent.act(o, global_step=10**9, explore=explore) for o in obs_seq])


@pytest.mark.parametrize("algo,mode", VARIANTS)
def test_checkpoint_roundtrip_same_actions(tmp_path, algo, mode):
    a = trained(algo, mode)
    path = tmp_path / "ck.pt"
    atomic_torch_save(a.state_dict(), path)
    b = agent_for(algo, mode, seed=99)  # different init and RNG, overwritten by the load
    obs = trajectory()
    assert not np.array_equal(rollout(a, obs, False), rollout(b, obs, False))
    b.load_state_dict(torch_load(path))
    assert np.array_equal(rollout(a, obs, False), rollout(b, obs, False))
    # the exploration RNG state (OU noise / sampling) comes back too: the same noisy actions
    a.load_state_dict(torch_load(path))
    b.load_state_dict(torch_load(path))
    assert np.array_equal(rollout(a, obs, True), rollout(b, obs, True))
    for k in a.optims:
        sa, sb = a.optims[k].state_dict()["state"], b.optims[k].state_dict()["state"]
        assert sa.keys() == sb.keys() and len(sa) > 0
        for i in sa:
            assert torch.equal(sa[i]["exp_avg"], sb[i]["exp_avg"])


@pytest.mark.parametrize("algo,mode", VARIANTS)
def test_exported_numpy_policy_matches_torch_actor(tmp_path, algo, mode):
    a = trained(algo, mode)
    a.export_policy(tmp_path / POLICY_FILE, {"note": "test"})
    pol = load_policy(tmp_path)  # a run folder works as well as the file
    assert pol.algo == algo and pol.meta["run"]["note"] == "test"
    obs = trajectory(25)  # longer than the recurrent window: the rolling window is exercised
    want = rollout(a, obs, explore=False)
    for _ in range(2):  # reset() gives a fresh episode
        pol.reset()
        got = np.array([pol.act(o) for o in obs])
        assert got.shape == (25, 3) and got.dtype == np.float32
        np.testing.assert_allclose(got, want, atol=2e-5, rtol=0)
    assert np.all(np.abs(got) <= 1.0)
    if mode == "recurrent":  # history matters: the same last observation after another history acts differently
        pol.reset()
        fresh = pol.act(obs[-1])
        assert not np.allclose(fresh, got[-1], atol=1e-4)
    with pytest.raises(ValueError, match="shape"):
        pol.act(np.zeros(25))
    with pytest.raises(ValueError, match="NaN"):
        pol.act(np.full(26, np.nan))


def test_load_policy_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no policy file"):
        load_policy(tmp_path)
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a policy file"):
        load_policy(tmp_path / "bad.npz")
    save_policy(tmp_path / "p.npz", {}, {"format": "other/9"})
    with pytest.raises(ValueError, match="huauv-policy/1"):
        load_policy(tmp_path / "p.npz")


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path, monkeypatch):
    path = tmp_path / "f.bin"
    atomic_write_bytes(path, b"old")

    def fail(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        atomic_write_bytes(path, b"new")
    assert path.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.bin"]  # no temporary left behind
