"""What the four algorithm files share around their update rule: seeding, acting (random
start steps, the observation window of an LSTM policy), turning replay samples into tensors,
optimiser and network bookkeeping, save/load of the whole learner state, and policy export.

An algorithm file subclasses OffPolicyAgent, builds its networks and optimisers in
`build()`, and writes `explore_action()` and `train_step()`: the update rule, top to bottom.
"""

from __future__ import annotations

import json
from collections import deque
from typing import Any

import numpy as np
import torch

from huauv_stack.learn.agents.common import BC_NORMS, obs_normalizer, rng_state, set_rng_state

MODES = ("recurrent", "single")
PRECISIONS = ("auto", "bf16", "float32")


def cpu_has_bf16_matmul() -> bool:
    """AMX tiles or AVX-512 bf16: the CPU multiplies bfloat16 natively (else autocast emulates it, slowly)."""
    amx = getattr(torch.cpu, "_is_amx_tile_supported", None)
    avx = getattr(torch.cpu, "_is_avx512_bf16_supported", None)
    return bool((amx is not None and amx()) or (avx is not None and avx()))


def check_precision(precision: str) -> None:
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")


BF16_MIN_WIDTH = 512  # "auto" takes bf16 from this many outputs in the widest matrix on


def resolve_precision(cfg, arch: str) -> str:
    """The training precision that cfg.precision stands for (docs/performance.md, training).

    "auto" is bf16 where it was measured to pay on this kind of CPU and float32 elsewhere: bf16
    for the paper-sized MLP agents (512-512: 1.5-1.6x) and recurrent LSTM agents (mkldnn's LSTM
    over the window, 512 gate rows: 1.2-1.3x); float32 for the single-step LSTM (0.8x: its
    matrices are too small to win back the casts) and for small networks (the tiny reach tests'
    32-unit LSTM and 64-64 MLPs: 0.6-0.85x), and on a CPU without native bf16 matmuls."""
    precision = getattr(cfg, "precision", "float32")
    check_precision(precision)
    if precision != "auto":
        return precision
    if not cpu_has_bf16_matmul():
        return "float32"
    if arch == "lstm":
        if cfg.mode == "single":
            return "float32"
        width = max(4 * cfg.lstm_hidden, *cfg.hidden)
    else:
        width = max(*cfg.actor_hidden, *cfg.critic_hidden)
    return "bf16" if width >= BF16_MIN_WIDTH else "float32"


def adam(params, lr: float) -> torch.optim.Optimizer:
    """Adam with the fused CPU kernel (one pass over all parameters: measured 6.3 -> 5.8 ms on a
    single-mode TD3-LSTM step)."""
    return torch.optim.Adam(params, lr=lr, fused=True)


def last(x: torch.Tensor) -> np.ndarray:
    """The last position's vector of (..., A) as numpy (the action at the newest observation)."""
    return x.reshape(-1, x.shape[-1])[-1].numpy()


class OffPolicyAgent:
    algo: str = "?"
    arch: str = "mlp"  # "mlp" or "lstm"

    def __init__(self, obs_dim: int, act_dim: int, cfg, max_steps: int, seed: int, obs_low=None, obs_high=None):
        self.obs_dim, self.act_dim, self.cfg = int(obs_dim), int(act_dim), cfg
        self.max_steps = int(max_steps)
        self.seed = int(seed)
        self.rng = np.random.default_rng(seed)  # random actions, OU noise, replay sampling
        self.gen = torch.Generator().manual_seed(seed)  # torch-side noise: SAC sampling, TD3 smoothing
        torch.manual_seed(seed)  # network initialisation
        low = np.full(obs_dim, -np.inf) if obs_low is None else np.asarray(obs_low)
        high = np.full(obs_dim, np.inf) if obs_high is None else np.asarray(obs_high)
        self.obs_offset, self.obs_scale = obs_normalizer(low, high)
        self._offset_t = torch.from_numpy(self.obs_offset)
        self._scale_t = torch.from_numpy(self.obs_scale)
        if self.arch == "lstm":
            if cfg.mode not in MODES:
                raise ValueError(f"mode must be one of {MODES}, got {cfg.mode!r}")
            self.window = int(cfg.window) if cfg.mode == "recurrent" else 1
        else:
            self.window = 1
        self._hist: deque[np.ndarray] = deque(maxlen=self.window)
        self.n_updates = 0  # gradient steps taken
        self.nets: dict[str, torch.nn.Module] = {}
        self.optims: dict[str, torch.optim.Optimizer] = {}
        self.demo = None  # labelled buffer (act = the demonstrator's action), see agents.imitation
        self.bc_weight, self.q_weight = 0.0, 1.0
        self.bc_scramble: tuple[int, ...] = ()  # observation features replaced by noise in the BC input
        self.bc_norm = "mse"  # the BC action error, one of BC_NORMS
        self.precision = resolve_precision(cfg, self.arch)
        self.build()

    # -- to be written by each algorithm ---------------------------------------------------
    def build(self) -> None:
        raise NotImplementedError

    def policy_action(self, obs: torch.Tensor, explore: bool) -> np.ndarray:
        """The action at the last observation of obs ((1, D) for an MLP, the episode's window
        (1, T, D) for an LSTM): the behaviour policy (noise or sampling) or the deterministic one."""
        raise NotImplementedError

    def train_step(self, b: dict[str, torch.Tensor], clock: int, global_step: int) -> dict[str, float]:
        raise NotImplementedError

    def on_episode_start(self) -> None:
        pass

    def extra_state(self) -> dict[str, Any]:
        return {}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        pass

    # -- acting ----------------------------------------------------------------------------
    def reset_episode(self) -> None:
        self._hist.clear()
        self.on_episode_start()

    def _obs_input(self) -> torch.Tensor:
        x = torch.from_numpy(np.stack(self._hist))
        x = (x - self._offset_t) * self._scale_t
        return x[-1:] if self.arch == "mlp" else x[None]

    @torch.no_grad()
    def act(self, obs: np.ndarray, global_step: int, explore: bool = True) -> np.ndarray:
        """Training-time action: uniform random for the first start_steps global steps, then
        the behaviour policy (explore=True) or the deterministic one."""
        self._hist.append(np.asarray(obs, np.float32))
        if explore and global_step < self.cfg.start_steps:
            return self.rng.uniform(-1.0, 1.0, self.act_dim).astype(np.float32)
        a = self.policy_action(self._obs_input(), explore)
        return np.clip(np.asarray(a, np.float32).reshape(self.act_dim), -1.0, 1.0)

    # -- learning --------------------------------------------------------------------------
    def autocast(self):
        """The region of a gradient step: bfloat16 autocast on float32 master weights when the
        precision is bf16 (the output layers stay float32: networks.full_precision), a no-op else."""
        return torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.precision == "bf16")

    @staticmethod
    def descend(opt: torch.optim.Optimizer, loss: torch.Tensor) -> None:
        """One optimiser step on loss. Autocast caches the bfloat16 copy of each weight for its
        region; the step changes the weights, so the cache is dropped after it."""
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if torch.is_autocast_enabled("cpu"):
            torch.clear_autocast_cache()

    def sample(self, buffer) -> dict[str, Any]:
        """A replay batch as tensors, observations normalised.

        MLP: obs, next_obs (N, D); act (N, A); rew, done (N, 1), N = batch_size transitions.
        LSTM: obs (B, T, D) is the online networks' input and next_obs (B, T', D) the target
        networks', whose outputs from position `off` on line up with obs's positions; act
        (B, T, A); rew, done, w (B, T, 1), w the loss weight of each position (summing to 1).
        Single mode: T = T' = 1, off = 0, B = batch_size uniform transitions. Recurrent mode:
        B = ceil(batch_size / (window - burn_in)) episode windows, T = window, next_obs the
        window plus the observation after it (T' = T + 1, off = 1); a position carries loss
        after the burn-in, or from the start when the window begins at its episode's start.
        """
        n = self.cfg.batch_size
        if self.arch == "lstm" and self.window > 1:
            H, burn = self.window, self.cfg.burn_in
            s = buffer.sample_sequences(-(-n // (H - burn)), H, self.rng)
            pos = np.arange(H)[None, :]
            w = s["mask"] & ((pos >= burn) | s["start"][:, None])
            w = torch.from_numpy(w.astype(np.float32) / w.sum())[..., None]
            obs = self._norm(s["obs"])
            return {
                "obs": obs[:, :H],
                "next_obs": obs,
                "off": 1,
                "act": torch.from_numpy(s["act"]),
                "rew": torch.from_numpy(s["rew"])[..., None],
                "done": torch.from_numpy(s["done"])[..., None],
                "w": w,
            }
        s = buffer.sample(n, self.rng)
        b = {
            "obs": self._norm(s["obs"]),
            "next_obs": self._norm(s["next_obs"]),
            "act": torch.from_numpy(s["act"]),
            "rew": torch.from_numpy(s["rew"])[:, None],
            "done": torch.from_numpy(s["done"])[:, None],
        }
        if self.arch == "lstm":  # the authors' use: one step from a zero hidden state
            b = {k: v[:, None] for k, v in b.items()}
            b["off"] = 0
            b["w"] = torch.full((n, 1, 1), 1.0 / n)
        return b

    def _norm(self, x: np.ndarray) -> torch.Tensor:
        return (torch.from_numpy(x) - self._offset_t) * self._scale_t

    def update(self, buffer, global_step: int) -> dict[str, float]:
        """Called at every env step once learning has started: every cfg.train_every env steps,
        cfg.gradient_steps gradient steps (the paper: 1 and 1). The clock of the actor period
        is the env step t for the paper's setting; in general it is the gradient step index
        (t // train_every) * gradient_steps + j. Returns the last step's losses ({} if none)."""
        every, n = self.cfg.train_every, self.cfg.gradient_steps
        if global_step % every:
            return {}
        logs: dict[str, float] = {}
        for j in range(n):
            batch = self.sample(buffer)
            with self.autocast():
                logs = self.train_step(batch, (global_step // every) * n + j, global_step)
            self.n_updates += 1
        return logs

    # -- behaviour cloning (agents.imitation) ----------------------------------------------
    def use_demonstrations(self, demo, bc_weight: float, q_weight: float, scramble: tuple[int, ...] = (),
                           norm: str = "mse") -> None:
        if norm not in BC_NORMS:
            raise ValueError(f"bc_loss must be one of {BC_NORMS}, got {norm!r}")
        self.demo, self.bc_weight, self.q_weight, self.bc_norm = demo, float(bc_weight), float(q_weight), norm
        bad = [i for i in scramble if not 0 <= i < self.obs_dim]
        if bad:
            raise ValueError(f"scramble_features {bad} outside the observation's 0..{self.obs_dim - 1}")
        self.bc_scramble = tuple(int(i) for i in scramble)

    def actor_mean(self, obs: torch.Tensor) -> torch.Tensor:
        """The deterministic action per position (a stochastic actor's tanh(mean))."""
        out = self.actor(obs)
        return torch.tanh(out[0]) if isinstance(out, tuple) else out

    def bc_loss(self) -> torch.Tensor:
        """The actor's action error on a batch of the labelled buffer: squared ("mse", the
        conditional mean) or absolute ("l1", the conditional median), summed over the action."""
        b = self.sample(self.demo)
        obs = b["obs"]
        if self.bc_scramble:  # uniform over the normalised range [-1, 1]: carries no information
            obs = obs.clone()
            idx = list(self.bc_scramble)
            obs[..., idx] = torch.rand(obs[..., idx].shape, generator=self.gen) * 2.0 - 1.0
        diff = self.actor_mean(obs) - b["act"]
        err = (diff.abs() if self.bc_norm == "l1" else diff**2).sum(-1, keepdim=True)
        return (b["w"] * err).sum() if "w" in b else err.mean()

    def actor_objective(self, rl_loss: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        """The actor loss to minimise: the algorithm's own, or with a labelled buffer and
        bc_weight > 0, TD3+BC's q_weight * rl_loss / mean|Q| + bc_weight * BC loss."""
        if self.demo is None or self.bc_weight <= 0.0:
            return rl_loss
        scale = self.q_weight / q.detach().abs().mean().clamp_min(1e-6)
        return scale * rl_loss + self.bc_weight * self.bc_loss()

    def bc_step(self) -> float:
        """One actor-only behaviour-cloning step (the pretraining before the RL phase)."""
        with self.autocast():
            loss = self.bc_loss()
            self.descend(self.actor_opt, loss)
        return float(loss.item())

    # -- state -----------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "algo": self.algo,
            "nets": {k: v.state_dict() for k, v in self.nets.items()},
            "optims": {k: v.state_dict() for k, v in self.optims.items()},
            "rng": rng_state(self.rng),
            "gen": self.gen.get_state(),
            "n_updates": self.n_updates,
            "extra": self.extra_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["algo"] != self.algo:
            raise ValueError(f"checkpoint is for {state['algo']!r}, not {self.algo!r}")
        for k, v in self.nets.items():
            v.load_state_dict(state["nets"][k])
        for k, v in self.optims.items():
            fused = [(g.get("fused"), g.get("foreach")) for g in v.param_groups]
            v.load_state_dict(state["optims"][k])
            for g, (f, fe) in zip(v.param_groups, fused, strict=True):  # a checkpoint's flags are not the learner's
                g["fused"], g["foreach"] = f, fe
        set_rng_state(self.rng, state["rng"])
        self.gen.set_state(state["gen"])
        self.n_updates = int(state["n_updates"])
        self.load_extra_state(state["extra"])

    # -- export ----------------------------------------------------------------------------
    def policy_params(self) -> dict[str, np.ndarray]:
        return {k: v.detach().cpu().numpy().copy() for k, v in self.nets["actor"].state_dict().items()}

    def policy_meta(self) -> dict[str, Any]:
        return {
            "algo": self.algo,
            "arch": self.arch,
            "mode": getattr(self.cfg, "mode", "mlp"),
            "window": self.window,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "obs_offset": self.obs_offset.tolist(),
            "obs_scale": self.obs_scale.tolist(),
            "stochastic": self.nets["actor"].log_std is not None,
        }

    def export_policy(self, path, extra_meta: dict[str, Any] | None = None) -> None:
        from huauv_stack.learn.agents.common import save_policy

        meta = self.policy_meta()
        if extra_meta:
            meta["run"] = json.loads(json.dumps(extra_meta, default=str))
        save_policy(path, self.policy_params(), meta)


class EntropyTuning:
    """SAC's stochastic acting and learned entropy weight, shared by sac-lstm and sac-mlp:
    alpha = exp(log_alpha), tuned toward target_entropy = target_entropy_per_dim x dim(A)."""

    def init_entropy(self, cfg, act_dim: int) -> None:
        import math

        self.log_alpha = torch.tensor([math.log(cfg.alpha)], requires_grad=True)
        self.alpha_opt = adam([self.log_alpha], cfg.lr)
        self.target_entropy = cfg.target_entropy_per_dim * act_dim

    @property
    def alpha(self) -> float:
        return float(self.log_alpha.exp().item())

    def policy_action(self, obs, explore: bool) -> np.ndarray:
        a, _, greedy = self.actor.sample(obs, self.gen)
        return last(a if explore else greedy)

    def update_alpha(self, logp: torch.Tensor, weight: torch.Tensor | None = None) -> None:
        """One step on the alpha loss; `weight` (summing to 1) weights the samples, else the mean."""
        x = self.log_alpha * (logp.detach().float() + self.target_entropy)
        alpha_loss = -(weight * x).sum() if weight is not None else -x.mean()
        self.descend(self.alpha_opt, alpha_loss)

    def extra_state(self) -> dict:
        return {"log_alpha": self.log_alpha.detach().clone()}

    def load_extra_state(self, state: dict) -> None:
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
