"""DDPG-MLP, the earlier work's deterministic baseline ("Det. Grando et al." in the paper's
table): an MLP actor 26-512-512-3 (tanh) and one MLP critic 512-512, with targets; Ornstein-
Uhlenbeck exploration noise; the actor and the targets updated every step. One critic and no
target smoothing: the single-critic method the paper's double critics are compared with.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from huauv_stack.learn.agents.base import OffPolicyAgent, adam, check_precision, last
from huauv_stack.learn.agents.common import OUNoise, hard_update, require_at_least, soft_update
from huauv_stack.learn.agents.networks import Actor, Critic


@dataclass(frozen=True)
class Config:
    actor_hidden: tuple[int, ...] = (512, 512)  # actor layers (the earlier work's 26-512-512-3)
    critic_hidden: tuple[int, ...] = (512, 512)  # critic layers (the earlier work's 512-512)
    lr: float = 1e-3  # Adam learning rate, actor and critic (paper)
    batch_size: int = 256  # transitions per gradient step (paper)
    buffer_size: int = 1_000_000  # replay capacity in transitions
    gamma: float = 0.99  # discount
    tau: float = 0.005  # target soft-update rate
    start_steps: int = 5_000  # global steps of uniform random actions; learning starts after them
    train_every: int = 1  # env steps between gradient phases (paper: 1; >1 trades learning for speed)
    gradient_steps: int = 1  # gradient steps per phase (paper: 1)
    precision: str = "auto"  # gradient steps in "bf16" (autocast, float32 weights) or "float32"; "auto": see base.py
    ou_theta: float = 0.15  # OU exploration noise: mean reversion per step
    ou_sigma: float = 0.2  # OU exploration noise: scale per step
    ou_dt: float = 1.0  # OU exploration noise: time step (in steps)

    def check(self) -> None:
        check_precision(self.precision)
        require_at_least(self, 1, "batch_size", "buffer_size", "train_every", "gradient_steps")
        require_at_least(self, 0, "start_steps")
        if not self.actor_hidden or not self.critic_hidden or min(self.actor_hidden + self.critic_hidden) < 1:
            raise ValueError("actor_hidden and critic_hidden must be non-empty lists of positive sizes")


class Agent(OffPolicyAgent):
    algo = "ddpg-mlp"
    arch = "mlp"

    def build(self) -> None:
        c, o, a = self.cfg, self.obs_dim, self.act_dim
        self.actor, self.actor_t = Actor(o, a, c.actor_hidden), Actor(o, a, c.actor_hidden)
        self.q1, self.q1_t = Critic(o, a, c.critic_hidden), Critic(o, a, c.critic_hidden)
        for tgt, src in ((self.actor_t, self.actor), (self.q1_t, self.q1)):
            hard_update(tgt, src)
            tgt.requires_grad_(False)
        self.nets = {"actor": self.actor, "q1": self.q1, "actor_t": self.actor_t, "q1_t": self.q1_t}
        self.actor_opt = adam(self.actor.parameters(), c.lr)
        self.q_opt = adam(self.q1.parameters(), c.lr)
        self.optims = {"actor": self.actor_opt, "q": self.q_opt}
        self.noise = OUNoise(a, c.ou_theta, c.ou_sigma, c.ou_dt)

    def on_episode_start(self) -> None:
        self.noise.reset()

    def policy_action(self, obs, explore: bool) -> np.ndarray:
        a = last(self.actor(obs))
        return a + self.noise.sample(self.rng) if explore else a

    def train_step(self, b, clock: int, global_step: int) -> dict[str, float]:
        c = self.cfg
        obs, act = b["obs"], b["act"]
        with torch.no_grad():
            y = b["rew"] + c.gamma * (1.0 - b["done"]) * self.q1_t(b["next_obs"], self.actor_t(b["next_obs"]))
        q1 = self.q1(obs, act)
        q_loss = F.mse_loss(q1, y)
        self.descend(self.q_opt, q_loss)
        self.q1.requires_grad_(False)
        q = self.q1(obs, self.actor(obs))
        actor_loss = self.actor_objective(-q.mean(), q)
        self.descend(self.actor_opt, actor_loss)
        self.q1.requires_grad_(True)
        soft_update(self.actor_t, self.actor, c.tau)
        soft_update(self.q1_t, self.q1, c.tau)
        return {"q_loss": q_loss.item(), "q1": q1.mean().item(), "actor_loss": actor_loss.item()}

    def extra_state(self) -> dict:
        return {"ou": torch.from_numpy(self.noise.x.copy())}

    def load_extra_state(self, state: dict) -> None:
        self.noise.x[:] = state["ou"].numpy()
