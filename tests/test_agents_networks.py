"""Networks: the one-step LSTM shortcut equals nn.LSTM from a zero state (values and
gradients); train_every spaces the gradient steps."""

import numpy as np
import torch

from huauv_stack.learn.agents import algo_module, make_agent
from huauv_stack.learn.agents.common import ReplayBuffer
from huauv_stack.learn.agents.networks import Actor, Critic

torch.set_num_threads(1)


def test_single_step_lstm_equals_nn_lstm():
    torch.manual_seed(0)
    net = Critic(26, 3, (32,), lstm_hidden=16)
    x = torch.randn(50, 1, 26)
    fast = net.features(x)
    slow, _ = net.lstm(x)
    torch.testing.assert_close(fast, slow, rtol=0, atol=1e-6)
    a = torch.rand(50, 1, 3) * 2 - 1
    net(x, a).sum().backward()
    g_fast = net.lstm.weight_ih_l0.grad.clone()
    net.zero_grad()
    out, _ = net.lstm(x)
    net.q(net.body(torch.cat([out, a], -1))).sum().backward()
    torch.testing.assert_close(g_fast, net.lstm.weight_ih_l0.grad, rtol=1e-5, atol=1e-6)
    actor = Actor(26, 3, (32,), lstm_hidden=16, stochastic=True)
    mean, log_std = actor(x)
    assert mean.shape == (50, 1, 3) and torch.all(log_std >= -5) and torch.all(log_std <= 2)


def test_train_every_spaces_gradient_steps():
    cfg = algo_module("ddpg-mlp").Config(actor_hidden=(16,), critic_hidden=(16,), batch_size=8, train_every=4,
                                         gradient_steps=2)
    agent = make_agent("ddpg-mlp", 26, 3, cfg, max_steps=100, seed=0)
    buf = ReplayBuffer(100, 26, 3)
    rng = np.random.default_rng(0)
    for i in range(50):
        buf.add(rng.normal(size=26), rng.uniform(-1, 1, 3), 0.0, rng.normal(size=26), False, 0, i)
    did = [bool(agent.update(buf, t)) for t in range(1, 21)]
    assert did == [t % 4 == 0 for t in range(1, 21)]
    assert agent.n_updates == 5 * 2


def test_default_sizes_are_the_papers():
    """The baselines use the earlier work's sizes (actor 26-512-512-3, critic 512-512); the LSTM
    agents have two critics, the baselines one (the single-critic methods the paper compares)."""
    shapes = {}
    for algo in ("td3-lstm", "sac-lstm", "ddpg-mlp", "sac-mlp"):
        agent = make_agent(algo, 26, 3, max_steps=1000, seed=0)
        shapes[algo] = {k: [tuple(p.shape) for p in v.parameters()] for k, v in agent.nets.items()}
        assert agent.cfg.lr == 1e-3 and agent.cfg.batch_size == 256
    for algo in ("ddpg-mlp", "sac-mlp"):
        actor = [s for s in shapes[algo]["actor"] if len(s) == 2]
        assert actor[:3] == [(512, 26), (512, 512), (3, 512)]
        assert [s for s in shapes[algo]["q1"] if len(s) == 2] == [(512, 29), (512, 512), (1, 512)]
        assert "q2" not in shapes[algo]
    for algo in ("td3-lstm", "sac-lstm"):
        assert {"q1", "q2", "q1_t", "q2_t"} <= set(shapes[algo])
        assert shapes[algo]["q1"][0] == (4 * 128, 26)  # LSTM input weights of each critic
        assert shapes[algo]["actor"][0] == (4 * 128, 26)
