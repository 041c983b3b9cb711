"""SAC-LSTM, the paper's stochastic agent (Algorithm 2): a tanh-Gaussian LSTM actor and two LSTM
critics with targets, soft Bellman targets with the minimum of the two target critics, automatic
entropy tuning (alpha learned toward a target entropy of -dim(A)), and the actor, alpha and
target updates every policy_freq(t) steps (the same schedule as TD3-LSTM).

The critic target samples the next action from the current actor, as in SAC; no actor target
is kept (the paper's pseudocode lists one, but nothing in the update reads it).

mode="single": the authors' one-step LSTM; mode="recurrent" (default): the last `window`
observations of the episode, in training and when acting.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from huauv_stack.learn.agents.base import MODES, EntropyTuning, OffPolicyAgent, adam, check_precision
from huauv_stack.learn.agents.common import hard_update, policy_freq, require_at_least, soft_update
from huauv_stack.learn.agents.networks import Actor, Critic


@dataclass(frozen=True)
class Config:
    mode: str = "recurrent"  # "recurrent": LSTM over the last `window` observations; "single": one step (paper)
    window: int = 8  # observations the LSTM sees in recurrent mode (1.6 s at 5 Hz)
    burn_in: int = 4  # window positions that only warm the LSTM up (no loss) unless at an episode start
    lstm_hidden: int = 128  # LSTM units of the actor and of each critic
    hidden: tuple[int, ...] = (256,)  # dense layers after the LSTM
    lr: float = 1e-3  # Adam learning rate: actor, critics and alpha (paper)
    batch_size: int = 256  # transitions (windows) per gradient step (paper)
    buffer_size: int = 1_000_000  # replay capacity in transitions
    gamma: float = 0.99  # discount
    tau: float = 0.005  # target soft-update rate
    start_steps: int = 5_000  # global steps of uniform random actions; learning starts after them (paper)
    train_every: int = 1  # env steps between gradient phases (paper: 1; >1 trades learning for speed)
    gradient_steps: int = 1  # gradient steps per phase (paper: 1)
    precision: str = "auto"  # gradient steps in "bf16" (autocast, float32 weights) or "float32"; "auto": see base.py
    policy_period: int = 0  # actor/alpha/target update period; 0: the paper's policy_freq(t) schedule
    autotune: bool = True  # learn the entropy weight alpha
    alpha: float = 0.2  # entropy weight: initial value with autotune, fixed without
    target_entropy_per_dim: float = -1.0  # target entropy = this x dim(A) (SAC: -dim(A))

    def check(self) -> None:
        check_precision(self.precision)
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        require_at_least(self, 1, "window", "batch_size", "buffer_size", "train_every", "gradient_steps", "lstm_hidden")
        require_at_least(self, 0, "policy_period", "start_steps")
        if not 0 <= self.burn_in < self.window:
            raise ValueError(f"burn_in must be in [0, window), got {self.burn_in} with window {self.window}")
        if self.alpha <= 0:
            raise ValueError(f"alpha must be > 0, got {self.alpha}")


class Agent(EntropyTuning, OffPolicyAgent):
    algo = "sac-lstm"
    arch = "lstm"

    def build(self) -> None:
        c, o, a = self.cfg, self.obs_dim, self.act_dim
        self.actor = Actor(o, a, c.hidden, c.lstm_hidden, stochastic=True)
        self.q1, self.q2 = Critic(o, a, c.hidden, c.lstm_hidden), Critic(o, a, c.hidden, c.lstm_hidden)
        self.q1_t, self.q2_t = Critic(o, a, c.hidden, c.lstm_hidden), Critic(o, a, c.hidden, c.lstm_hidden)
        for tgt, src in ((self.q1_t, self.q1), (self.q2_t, self.q2)):
            hard_update(tgt, src)
            tgt.requires_grad_(False)
        self.nets = {"actor": self.actor, "q1": self.q1, "q2": self.q2, "q1_t": self.q1_t, "q2_t": self.q2_t}
        self.actor_opt = adam(self.actor.parameters(), c.lr)
        self.q_opt = adam([*self.q1.parameters(), *self.q2.parameters()], c.lr)
        self.init_entropy(c, a)
        self.optims = {"actor": self.actor_opt, "q": self.q_opt, "alpha": self.alpha_opt}

    def period(self, global_step: int) -> int:
        return self.cfg.policy_period or policy_freq(global_step, self.max_steps)

    def train_step(self, b, clock: int, global_step: int) -> dict[str, float]:
        c = self.cfg
        obs, act, w, nxt, off = b["obs"], b["act"], b["w"], b["next_obs"], b["off"]
        alpha = self.log_alpha.exp().detach()
        # soft Bellman target with the minimum of the two target critics
        with torch.no_grad():
            a2, logp2, _ = self.actor.sample(nxt, self.gen)
            v_next = torch.min(self.q1_t(nxt, a2), self.q2_t(nxt, a2)) - alpha * logp2
            y = b["rew"] + c.gamma * (1.0 - b["done"]) * v_next[:, off:]
        q1, q2 = self.q1(obs, act), self.q2(obs, act)
        q_loss = (w * ((q1 - y) ** 2 + (q2 - y) ** 2)).sum()
        self.descend(self.q_opt, q_loss)
        logs = {"q_loss": q_loss.item(), "q1": (w * q1).sum().item(), "alpha": alpha.item()}
        # delayed actor, entropy weight and target updates, every policy_freq(t) steps
        if clock % self.period(global_step) == 0:
            self.q1.requires_grad_(False)  # the actor's gradient flows through the critics, not into them
            self.q2.requires_grad_(False)
            a, logp, _ = self.actor.sample(obs, self.gen)
            q = torch.min(self.q1(obs, a), self.q2(obs, a))
            actor_loss = self.actor_objective((w * (alpha * logp - q)).sum(), q)
            self.descend(self.actor_opt, actor_loss)
            self.q1.requires_grad_(True)
            self.q2.requires_grad_(True)
            if c.autotune:
                self.update_alpha(logp, w)
            soft_update(self.q1_t, self.q1, c.tau)
            soft_update(self.q2_t, self.q2, c.tau)
            logs.update(actor_loss=actor_loss.item(), entropy=-(w * logp).sum().item())
        return logs
