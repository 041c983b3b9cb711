"""TD3-LSTM, the paper's deterministic agent (Algorithm 1): an LSTM actor and two LSTM critics
with targets, clipped double-Q targets with target policy smoothing, Ornstein-Uhlenbeck
exploration noise, and the actor (and target) update every policy_freq(t) steps, where
policy_freq(t) = floor(1 / (0.5 - t / (3 max_steps))) grows from 2 to 6 over training.

mode="single" is the authors' code: the LSTM sees one observation from a zero hidden state.
mode="recurrent" (default) gives actor and critics the last `window` observations of the
episode (never across an episode start), in training and when acting.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from huauv_stack.learn.agents.base import MODES, OffPolicyAgent, adam, check_precision, last
from huauv_stack.learn.agents.common import OUNoise, hard_update, policy_freq, require_at_least, soft_update
from huauv_stack.learn.agents.networks import Actor, Critic


@dataclass(frozen=True)
class Config:
    mode: str = "recurrent"  # "recurrent": LSTM over the last `window` observations; "single": one step (paper)
    window: int = 8  # observations the LSTM sees in recurrent mode (1.6 s at 5 Hz)
    burn_in: int = 4  # window positions that only warm the LSTM up (no loss) unless at an episode start
    lstm_hidden: int = 128  # LSTM units of the actor and of each critic
    hidden: tuple[int, ...] = (256,)  # dense layers after the LSTM
    lr: float = 1e-3  # Adam learning rate, actor and critics (paper)
    batch_size: int = 256  # transitions (windows) per gradient step (paper)
    buffer_size: int = 1_000_000  # replay capacity in transitions
    gamma: float = 0.99  # discount
    tau: float = 0.005  # target soft-update rate
    start_steps: int = 5_000  # global steps of uniform random actions; learning starts after them (paper)
    train_every: int = 1  # env steps between gradient phases (paper: 1; >1 trades learning for speed)
    gradient_steps: int = 1  # gradient steps per phase (paper: 1)
    precision: str = "auto"  # gradient steps in "bf16" (autocast, float32 weights) or "float32"; "auto": see base.py
    policy_period: int = 0  # actor update period; 0: the paper's policy_freq(t) schedule
    policy_noise: float = 0.2  # std of the target policy smoothing noise
    noise_clip: float = 0.5  # clip of the target policy smoothing noise
    ou_theta: float = 0.15  # OU exploration noise: mean reversion per step
    ou_sigma: float = 0.2  # OU exploration noise: scale per step
    ou_dt: float = 1.0  # OU exploration noise: time step (in steps)

    def check(self) -> None:
        check_precision(self.precision)
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        require_at_least(self, 1, "window", "batch_size", "buffer_size", "train_every", "gradient_steps", "lstm_hidden")
        require_at_least(self, 0, "policy_period", "start_steps")
        if not 0 <= self.burn_in < self.window:
            raise ValueError(f"burn_in must be in [0, window), got {self.burn_in} with window {self.window}")


class Agent(OffPolicyAgent):
    algo = "td3-lstm"
    arch = "lstm"

    def build(self) -> None:
        c, o, a = self.cfg, self.obs_dim, self.act_dim
        self.actor = Actor(o, a, c.hidden, c.lstm_hidden)
        self.q1, self.q2 = Critic(o, a, c.hidden, c.lstm_hidden), Critic(o, a, c.hidden, c.lstm_hidden)
        self.actor_t = Actor(o, a, c.hidden, c.lstm_hidden)
        self.q1_t, self.q2_t = Critic(o, a, c.hidden, c.lstm_hidden), Critic(o, a, c.hidden, c.lstm_hidden)
        for tgt, src in ((self.actor_t, self.actor), (self.q1_t, self.q1), (self.q2_t, self.q2)):
            hard_update(tgt, src)
            tgt.requires_grad_(False)
        self.nets = {"actor": self.actor, "q1": self.q1, "q2": self.q2,
                     "actor_t": self.actor_t, "q1_t": self.q1_t, "q2_t": self.q2_t}
        self.actor_opt = adam(self.actor.parameters(), c.lr)
        self.q_opt = adam([*self.q1.parameters(), *self.q2.parameters()], c.lr)
        self.optims = {"actor": self.actor_opt, "q": self.q_opt}
        self.noise = OUNoise(a, c.ou_theta, c.ou_sigma, c.ou_dt)

    def on_episode_start(self) -> None:
        self.noise.reset()

    def policy_action(self, obs, explore: bool) -> np.ndarray:
        a = last(self.actor(obs))
        return a + self.noise.sample(self.rng) if explore else a

    def period(self, global_step: int) -> int:
        return self.cfg.policy_period or policy_freq(global_step, self.max_steps)

    def train_step(self, b, clock: int, global_step: int) -> dict[str, float]:
        c = self.cfg
        obs, act, w, nxt, off = b["obs"], b["act"], b["w"], b["next_obs"], b["off"]
        # critic targets: clipped double Q at a smoothed target action
        with torch.no_grad():
            a2 = self.actor_t(nxt)
            smooth = (torch.randn(a2.shape, generator=self.gen) * c.policy_noise).clamp(-c.noise_clip, c.noise_clip)
            a2 = (a2 + smooth).clamp(-1.0, 1.0)
            q_next = torch.min(self.q1_t(nxt, a2), self.q2_t(nxt, a2))[:, off:]
            y = b["rew"] + c.gamma * (1.0 - b["done"]) * q_next
        q1, q2 = self.q1(obs, act), self.q2(obs, act)
        q_loss = (w * ((q1 - y) ** 2 + (q2 - y) ** 2)).sum()
        self.descend(self.q_opt, q_loss)
        logs = {"q_loss": q_loss.item(), "q1": (w * q1).sum().item()}
        # delayed actor update and soft target updates, every policy_freq(t) steps
        if clock % self.period(global_step) == 0:
            self.q1.requires_grad_(False)  # the actor's gradient flows through Q1, not into it
            q = self.q1(obs, self.actor(obs))
            actor_loss = self.actor_objective(-(w * q).sum(), q)
            self.descend(self.actor_opt, actor_loss)
            self.q1.requires_grad_(True)
            soft_update(self.actor_t, self.actor, c.tau)
            soft_update(self.q1_t, self.q1, c.tau)
            soft_update(self.q2_t, self.q2, c.tau)
            logs["actor_loss"] = actor_loss.item()
        return logs

    def extra_state(self) -> dict:
        return {"ou": torch.from_numpy(self.noise.x.copy())}

    def load_extra_state(self, state: dict) -> None:
        self.noise.x[:] = state["ou"].numpy()
