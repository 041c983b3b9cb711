"""Target networks move by tau; the actor-update period follows the paper's policy_freq(t)."""

import math
from fractions import Fraction

import numpy as np
import pytest
import torch

from huauv_stack.learn.agents import ALGOS, algo_module, make_agent
from huauv_stack.learn.agents.common import ReplayBuffer, policy_freq, soft_update
from huauv_stack.learn.agents.networks import Critic

torch.set_num_threads(1)
D, A = 26, 3


def small_cfg(algo: str, **kw):
    mod = algo_module(algo)
    if algo.endswith("lstm"):
        base = dict(lstm_hidden=16, hidden=(16,), window=4, burn_in=1, batch_size=32)
    else:
        base = dict(actor_hidden=(32, 32), critic_hidden=(32, 32), batch_size=32)
    return mod.Config(**{**base, **kw})


def filled_buffer(n=400, seed=0):
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(1000, D, A)
    for i in range(n):
        buf.add(rng.normal(size=D), rng.uniform(-1, 1, A), rng.normal(), rng.normal(size=D), rng.random() < 0.05,
                i // 25, i % 25)
    return buf


def params(net):
    return [p.detach().clone() for p in net.parameters()]


def test_soft_update_formula():
    torch.manual_seed(0)
    src, tgt = Critic(D, A, (16,), 8), Critic(D, A, (16,), 8)
    before = params(tgt)
    soft_update(tgt, src, 0.005)
    for b, s, t in zip(before, src.parameters(), tgt.parameters(), strict=True):
        torch.testing.assert_close(t, 0.995 * b + 0.005 * s, rtol=0, atol=1e-7)
    soft_update(tgt, src, 1.0)
    for s, t in zip(src.parameters(), tgt.parameters(), strict=True):
        assert torch.equal(s, t)


@pytest.mark.parametrize("algo", ALGOS)
def test_targets_move_by_tau(algo):
    tau = 0.05
    agent = make_agent(algo, D, A, small_cfg(algo, tau=tau), max_steps=10_000, seed=0)
    buf = filled_buffer()
    pairs = [(k, k[:-2]) for k in agent.nets if k.endswith("_t")]
    assert len(pairs) == {"td3-lstm": 3, "sac-lstm": 2, "ddpg-mlp": 2, "sac-mlp": 1}[algo]
    old = {k: params(agent.nets[k]) for k, _ in pairs}
    logs = agent.train_step(agent.sample(buf), clock=0, global_step=0)  # clock 0: an actor/target step
    assert "actor_loss" in logs
    for k, src in pairs:
        for o, s, t in zip(old[k], agent.nets[src].parameters(), agent.nets[k].parameters(), strict=True):
            torch.testing.assert_close(t, (1 - tau) * o + tau * s.detach(), rtol=0, atol=1e-6)
        moved = max(float((t - o).abs().max()) for o, t in zip(old[k], agent.nets[k].parameters(), strict=True))
        assert moved > 0.0
    if algo.endswith("lstm"):  # off the actor period, targets stay put
        old = {k: params(agent.nets[k]) for k, _ in pairs}
        logs = agent.train_step(agent.sample(buf), clock=1, global_step=0)  # policy_freq(0) = 2
        assert "actor_loss" not in logs
        for k, _ in pairs:
            assert all(torch.equal(o, t) for o, t in zip(old[k], agent.nets[k].parameters(), strict=True))


def paper_formula(t: int, max_steps: int) -> int:
    return math.floor(1 / (Fraction(1, 2) - Fraction(t, 3 * max_steps)))


@pytest.mark.parametrize("max_steps", [750_000, 1500 * 500, 1000, 30, 7])
def test_policy_freq_at_0_half_max(max_steps):
    assert policy_freq(0, max_steps) == paper_formula(0, max_steps) == 2
    assert policy_freq(max_steps // 2, max_steps) == paper_formula(max_steps // 2, max_steps)
    if max_steps % 2 == 0:
        assert policy_freq(max_steps // 2, max_steps) == 3
    assert policy_freq(max_steps, max_steps) == paper_formula(max_steps, max_steps) == 6
    # note: in floating point 1 / (0.5 - t / (3 * max)) at t = max floors to 5, not 6
    for t in np.linspace(0, max_steps, 200).astype(int):
        assert policy_freq(int(t), max_steps) == paper_formula(int(t), max_steps)
    assert policy_freq(2 * max_steps, max_steps) == 6  # clamped past the end (the formula's pole is at 1.5 max)


@pytest.mark.parametrize("algo", ALGOS)
def test_actor_update_period(algo):
    """LSTM agents update the actor when t % policy_freq(t) == 0 (t the env step, one gradient
    step per env step); the MLP baselines of the earlier work update it every step."""
    max_steps = 60
    agent = make_agent(algo, D, A, small_cfg(algo, batch_size=8), max_steps=max_steps, seed=0)
    buf = filled_buffer(100)
    updated = [("actor_loss" in agent.update(buf, t)) for t in range(max_steps + 1)]
    if algo.endswith("lstm"):
        expected = [t % paper_formula(t, max_steps) == 0 for t in range(max_steps + 1)]
        assert sum(expected) < max_steps // 2
    else:
        expected = [True] * (max_steps + 1)
    assert updated == expected
    assert agent.n_updates == max_steps + 1
