"""Networks: the one-step LSTM shortcut equals nn.LSTM from a zero state (values and
gradients); train_every spaces the gradient steps."""

import numpy as np
import torch

from huauv_stack.agents import algo_module, make_agent
from huauv_stack.agents.common import ReplayBuffer
from huauv_stack.agents.networks import Actor, Critic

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
