"""Learning agents: TD3-LSTM and SAC-LSTM (the paper's double-critic agents) and the earlier
work's MLP baselines DDPG-MLP and SAC-MLP, on shared machinery (common.py: replay buffer with
sequence sampling, target updates, atomic save/load; base.py: acting, batching, state).

Importing this package imports numpy only; make_agent() and the algorithm modules need torch.
A trained policy is loaded by the companion's loader (huauv_stack/companion/policy.py,
huauv_stack/companion/loader.py), not from here: one way to load a policy (docs/design.md).
"""

from __future__ import annotations

from types import ModuleType

ALGOS = ("td3-lstm", "sac-lstm", "ddpg-mlp", "sac-mlp")

__all__ = ["ALGOS", "algo_module", "make_agent"]


def algo_module(name: str) -> ModuleType:
    """The algorithm's module: its Config dataclass and its Agent class."""
    if name not in ALGOS:
        raise ValueError(f"unknown algorithm {name!r} (choose from {', '.join(ALGOS)})")
    from huauv_stack.learn.agents import ddpg_mlp, sac_lstm, sac_mlp, td3_lstm  # torch

    return {"td3-lstm": td3_lstm, "sac-lstm": sac_lstm, "ddpg-mlp": ddpg_mlp, "sac-mlp": sac_mlp}[name]


def make_agent(name: str, obs_dim: int, act_dim: int, cfg=None, max_steps: int = 750_000, seed: int = 0,
               obs_low=None, obs_high=None):
    mod = algo_module(name)
    cfg = mod.Config() if cfg is None else cfg
    return mod.Agent(obs_dim, act_dim, cfg, max_steps=max_steps, seed=seed, obs_low=obs_low, obs_high=obs_high)
