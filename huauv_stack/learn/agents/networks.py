"""The actor and critic networks of all four algorithms.

An MLP network reads observations (..., D). An LSTM network reads windows of observations
(B, T, D) from a zero hidden state and answers at every position (B, T, ...): position k has
seen o_0..o_k of its window (an LSTM is causal, so zero padding after the real steps cannot leak
in). T = 1 is the authors' single-step use of the LSTM.

huauv_stack.companion.policy mirrors the actor's forward pass in numpy for inference without torch;
the parameter names here are that contract.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


def full_precision(layer: nn.Linear, h: torch.Tensor) -> torch.Tensor:
    """An output layer (Q value, action mean, log-std) in float32. Inside a bfloat16 autocast
    region (agents.base.OffPolicyAgent.autocast, training only) the LSTM and the hidden layers
    run in bfloat16 on float32 master weights; the outputs that enter the losses do not: bfloat16
    values between 64 and 128 are 0.5 apart, so a Q of 100 would be off by up to 0.25."""
    if torch.is_autocast_enabled("cpu"):
        with torch.autocast("cpu", enabled=False):
            return layer(h.float())
    return layer(h)


def mlp(sizes: list[int]) -> nn.Sequential:
    """Linear layers with ReLU between them and after the last one."""
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers)


class _Encoder(nn.Module):
    def __init__(self, obs_dim: int, lstm_hidden: int):
        super().__init__()
        self.lstm = nn.LSTM(obs_dim, lstm_hidden, batch_first=True) if lstm_hidden > 0 else None
        self.out_dim = lstm_hidden if lstm_hidden > 0 else obs_dim

    def features(self, obs: torch.Tensor) -> torch.Tensor:
        if self.lstm is None:
            return obs
        if obs.shape[-2] == 1:
            # one step from a zero state (the single mode, an episode's first step): the same
            # numbers as nn.LSTM, without the W_hh h0 = 0 product and the f * c0 = 0 term
            lstm = self.lstm
            i, _f, g, o = F.linear(obs, lstm.weight_ih_l0, lstm.bias_ih_l0 + lstm.bias_hh_l0).chunk(4, dim=-1)
            return torch.sigmoid(o) * torch.tanh(torch.sigmoid(i) * torch.tanh(g))
        out, _ = self.lstm(obs)
        return out


class Actor(_Encoder):
    """Deterministic: tanh(mean). Stochastic: a tanh-squashed Gaussian (mean, log_std)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...], lstm_hidden: int = 0, stochastic=False):
        super().__init__(obs_dim, lstm_hidden)
        self.body = mlp([self.out_dim, *hidden])
        last = hidden[-1] if hidden else self.out_dim
        self.mean = nn.Linear(last, act_dim)
        self.log_std = nn.Linear(last, act_dim) if stochastic else None

    def forward(self, obs: torch.Tensor):
        h = self.body(self.features(obs))
        mean = full_precision(self.mean, h)
        if self.log_std is None:
            return torch.tanh(mean)
        log_std = torch.tanh(full_precision(self.log_std, h))
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (log_std + 1.0)
        return mean, log_std

    def sample(self, obs: torch.Tensor, generator: torch.Generator | None = None):
        """(action in (-1, 1), log-probability (..., 1), deterministic action tanh(mean))."""
        mean, log_std = self(obs)
        std = log_std.exp()
        u = mean + std * torch.randn(mean.shape, generator=generator)
        a = torch.tanh(u)
        normal_logp = -0.5 * ((u - mean) / std) ** 2 - log_std - _HALF_LOG_2PI
        logp = (normal_logp - torch.log(1.0 - a.pow(2) + 1e-6)).sum(-1, keepdim=True)
        return a, logp, torch.tanh(mean)


class Critic(_Encoder):
    """Q(s, a): the observation (or its LSTM features) with the action, through an MLP to 1."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...], lstm_hidden: int = 0):
        super().__init__(obs_dim, lstm_hidden)
        self.body = mlp([self.out_dim + act_dim, *hidden])
        self.q = nn.Linear(hidden[-1] if hidden else self.out_dim + act_dim, 1)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """Q per position: act has the leading shape of obs ((B,) or (B, T))."""
        return full_precision(self.q, self.body(torch.cat([self.features(obs), act], dim=-1)))
