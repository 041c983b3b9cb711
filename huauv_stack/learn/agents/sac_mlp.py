"""SAC-MLP, the earlier work's stochastic baseline ("Sto. Grando et al." in the paper's table):
a tanh-Gaussian MLP actor 26-512-512-3 and one MLP critic 512-512 with its target (the paper
compares its double critics with this single-critic method; n_critics=2 gives standard SAC),
automatic entropy tuning, the actor updated every step.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from huauv_stack.learn.agents.base import EntropyTuning, OffPolicyAgent, adam, check_precision
from huauv_stack.learn.agents.common import hard_update, require_at_least, soft_update
from huauv_stack.learn.agents.networks import Actor, Critic


@dataclass(frozen=True)
class Config:
    actor_hidden: tuple[int, ...] = (512, 512)  # actor layers (the earlier work's 26-512-512-3)
    critic_hidden: tuple[int, ...] = (512, 512)  # critic layers (the earlier work's 512-512)
    n_critics: int = 1  # Q networks, the minimum taken (earlier work: 1)
    lr: float = 1e-3  # Adam learning rate: actor, critic and alpha (paper)
    batch_size: int = 256  # transitions per gradient step (paper)
    buffer_size: int = 1_000_000  # replay capacity in transitions
    gamma: float = 0.99  # discount
    tau: float = 0.005  # target soft-update rate
    start_steps: int = 5_000  # global steps of uniform random actions; learning starts after them
    train_every: int = 1  # env steps between gradient phases (paper: 1; >1 trades learning for speed)
    gradient_steps: int = 1  # gradient steps per phase (paper: 1)
    precision: str = "auto"  # gradient steps in "bf16" (autocast, float32 weights) or "float32"; "auto": see base.py
    autotune: bool = True  # learn the entropy weight alpha
    alpha: float = 0.2  # entropy weight: initial value with autotune, fixed without
    target_entropy_per_dim: float = -1.0  # target entropy = this x dim(A) (SAC: -dim(A))

    def check(self) -> None:
        check_precision(self.precision)
        require_at_least(self, 1, "batch_size", "buffer_size", "train_every", "gradient_steps")
        require_at_least(self, 0, "start_steps")
        if not self.actor_hidden or not self.critic_hidden or min(self.actor_hidden + self.critic_hidden) < 1:
            raise ValueError("actor_hidden and critic_hidden must be non-empty lists of positive sizes")
        if self.n_critics not in (1, 2):
            raise ValueError(f"n_critics must be 1 or 2, got {self.n_critics}")
        if self.alpha <= 0:
            raise ValueError(f"alpha must be > 0, got {self.alpha}")


class Agent(EntropyTuning, OffPolicyAgent):
    algo = "sac-mlp"
    arch = "mlp"

    def build(self) -> None:
        c, o, a = self.cfg, self.obs_dim, self.act_dim
        self.actor = Actor(o, a, c.actor_hidden, stochastic=True)
        self.qs = [Critic(o, a, c.critic_hidden) for _ in range(c.n_critics)]
        self.qs_t = [Critic(o, a, c.critic_hidden) for _ in range(c.n_critics)]
        for tgt, src in zip(self.qs_t, self.qs, strict=True):
            hard_update(tgt, src)
            tgt.requires_grad_(False)
        self.nets = {"actor": self.actor}
        for i, (q, qt) in enumerate(zip(self.qs, self.qs_t, strict=True), start=1):
            self.nets[f"q{i}"], self.nets[f"q{i}_t"] = q, qt
        self.actor_opt = adam(self.actor.parameters(), c.lr)
        self.q_opt = adam([p for q in self.qs for p in q.parameters()], c.lr)
        self.init_entropy(c, a)
        self.optims = {"actor": self.actor_opt, "q": self.q_opt, "alpha": self.alpha_opt}

    def train_step(self, b, clock: int, global_step: int) -> dict[str, float]:
        c = self.cfg
        obs, act = b["obs"], b["act"]
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            a2, logp2, _ = self.actor.sample(b["next_obs"], self.gen)
            q_next = torch.stack([qt(b["next_obs"], a2) for qt in self.qs_t]).min(0).values
            y = b["rew"] + c.gamma * (1.0 - b["done"]) * (q_next - alpha * logp2)
        qs = [q(obs, act) for q in self.qs]
        q_loss = sum(F.mse_loss(q, y) for q in qs)
        self.descend(self.q_opt, q_loss)
        for q in self.qs:
            q.requires_grad_(False)
        a, logp, _ = self.actor.sample(obs, self.gen)
        q_pi = torch.stack([q(obs, a) for q in self.qs]).min(0).values
        actor_loss = self.actor_objective((alpha * logp - q_pi).mean(), q_pi)
        self.descend(self.actor_opt, actor_loss)
        for q in self.qs:
            q.requires_grad_(True)
        if c.autotune:
            self.update_alpha(logp)
        for q, qt in zip(self.qs, self.qs_t, strict=True):
            soft_update(qt, q, c.tau)
        return {"q_loss": q_loss.item(), "q1": qs[0].mean().item(), "actor_loss": actor_loss.item(),
                "alpha": alpha.item(), "entropy": -logp.mean().item()}
