"""Machinery shared by every algorithm (Stable-Baselines3 keeps it in one place too): the replay
buffer with uniform and sequence sampling, the paper's actor-update schedule, OU noise, target
soft updates, atomic file writes, RNG state capture, config (de)serialisation and run metadata.

numpy only at import; torch is imported where a function needs it, so that the numpy parts
(buffer, schedule, noise) serve tools that ship without torch.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import platform
import random
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from huauv_stack.companion.policy import FORMAT as POLICY_FORMAT

# -- the paper's actor update period ---------------------------------------------------------


def policy_freq(t: int, max_steps: int) -> int:
    """floor(1 / (0.5 - t / (3 max_steps))): 2 at t = 0, 3 at max/2, 6 at max.

    Evaluated exactly in integers, floor(6 M / (3 M - 2 t)): in floating point 0.5 - 1/3 is
    0.16666666666666669 and the value at t = max_steps would come out 5, not 6. t is clamped
    to [0, max_steps] (the formula has a pole at 1.5 max_steps).
    """
    if max_steps <= 0:
        raise ValueError(f"max_steps must be > 0, got {max_steps}")
    t = min(max(int(t), 0), int(max_steps))
    return (6 * max_steps) // (3 * max_steps - 2 * t)


# The behaviour-cloning error. Where the demonstrator's labels for nearly one observation split
# between a turn left and right, the squared error's minimiser is their mean, a weaker turn; the
# absolute error's is their median, the majority's side. (Probed against td3-lstm's hover in
# env2 in session 17: not its cause, docs/agents.md "The median of split labels".)
BC_NORMS = ("mse", "l1")


# -- exploration noise -----------------------------------------------------------------------


class OUNoise:
    """Ornstein-Uhlenbeck process x += theta (mu - x) dt + sigma sqrt(dt) N(0, 1), per episode."""

    def __init__(self, dim: int, theta: float = 0.15, sigma: float = 0.2, dt: float = 1.0, mu: float = 0.0):
        self.dim, self.theta, self.sigma, self.dt, self.mu = dim, theta, sigma, dt, mu
        self.x = np.full(dim, mu, dtype=np.float64)

    def reset(self) -> None:
        self.x[:] = self.mu

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        self.x += self.theta * (self.mu - self.x) * self.dt + self.sigma * np.sqrt(self.dt) * rng.standard_normal(
            self.dim
        )
        return self.x.astype(np.float32)


# -- replay buffer ---------------------------------------------------------------------------


class ReplayBuffer:
    """Preallocated ring buffer of transitions (s, a, r, s', terminated).

    Each transition also stores its episode id and its index within the episode, so that
    sequence sampling can cut windows that never cross an episode boundary (nor the ring's
    write point, where old and new data meet). `done` is `terminated` only: a time-out
    (truncation) still bootstraps.
    """

    FIELDS = ("obs", "act", "rew", "next_obs", "done", "episode", "step")

    def __init__(self, capacity: int, obs_dim: int, act_dim: int):
        if capacity <= 0:
            raise ValueError(f"buffer capacity must be > 0, got {capacity}")
        self.capacity, self.obs_dim, self.act_dim = int(capacity), int(obs_dim), int(act_dim)
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.act = np.zeros((capacity, act_dim), np.float32)
        self.rew = np.zeros(capacity, np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.done = np.zeros(capacity, np.float32)
        self.episode = np.full(capacity, -1, np.int64)  # -1: never written
        self.step = np.zeros(capacity, np.int64)
        self.ptr = 0  # next slot to write
        self.size = 0  # filled slots

    def __len__(self) -> int:
        return self.size

    def add(self, obs, act, rew: float, next_obs, terminated: bool, episode: int, step: int) -> None:
        i = self.ptr
        self.obs[i] = obs
        self.act[i] = act
        self.rew[i] = rew
        self.next_obs[i] = next_obs
        self.done[i] = float(terminated)
        self.episode[i] = episode
        self.step[i] = step
        self.ptr = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """Uniform transitions: obs (B, D), act (B, A), rew (B,), next_obs (B, D), done (B,)."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty buffer")
        idx = rng.integers(0, self.size, batch)
        return {
            "obs": self.obs[idx],
            "act": self.act[idx],
            "rew": self.rew[idx],
            "next_obs": self.next_obs[idx],
            "done": self.done[idx],
        }

    def sample_sequences(self, batch: int, length: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """Windows of up to `length` consecutive transitions of one episode, ending at a
        uniformly drawn transition t.

        A window never crosses an episode start (nor the ring's write point): it holds the
        L = min(length, run of the episode up to t) transitions t-L+1..t, left-aligned and
        zero-padded after. Transition k of a window is (obs[:, k], act[:, k], rew[:, k],
        obs[:, k + 1], done[:, k]) for k < L: obs holds the L + 1 observations o_{t-L+1..t+1}.
        Shapes: obs (B, length + 1, D); act (B, length, A); rew, done, mask (B, length);
        len (B,); start (B,): True where the window begins at its episode's first step.
        """
        if self.size == 0:
            raise ValueError("cannot sample from an empty buffer")
        H, cap = int(length), self.capacity
        t = rng.integers(0, self.size, batch)
        back = np.arange(H)  # 0..H-1 steps back from t
        slots = (t[:, None] - back[None, :]) % cap
        same = (self.episode[slots] == self.episode[t][:, None]) & (self.step[slots] == self.step[t][:, None] - back)
        L = np.cumprod(same, axis=1).sum(axis=1)  # run of consecutive same-episode slots ending at t, >= 1
        pos = np.arange(H)[None, :]
        mask = pos < L[:, None]
        src = (t[:, None] - L[:, None] + 1 + pos) % cap
        rows = np.arange(batch)
        obs = np.zeros((batch, H + 1, self.obs_dim), np.float32)
        obs[:, :H] = np.where(mask[..., None], self.obs[src], 0.0)
        obs[rows, L] = self.next_obs[t]
        return {
            "obs": obs,
            "act": np.where(mask[..., None], self.act[src], 0.0).astype(np.float32),
            "rew": np.where(mask, self.rew[src], 0.0).astype(np.float32),
            "done": np.where(mask, self.done[src], 0.0).astype(np.float32),
            "mask": mask,
            "len": L,
            "start": self.step[src[:, 0]] == 0,
        }

    # persistence: the filled part only, as torch tensors (a checkpoint is one torch file)
    def state_dict(self) -> dict[str, Any]:
        import torch

        n = self.size
        return {
            "capacity": self.capacity,
            "ptr": self.ptr,
            "size": n,
            **{k: torch.from_numpy(getattr(self, k)[:n].copy()) for k in self.FIELDS},
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if int(state["capacity"]) != self.capacity:
            raise ValueError(f"buffer capacity {self.capacity} != checkpoint's {state['capacity']}")
        n = int(state["size"])
        for k in self.FIELDS:
            getattr(self, k)[:n] = state[k].numpy()
        self.episode[n:] = -1
        self.ptr, self.size = int(state["ptr"]), n


# -- target networks ---------------------------------------------------------------------------


def soft_update(target, source, tau: float) -> None:
    """target <- tau * source + (1 - tau) * target, for every parameter (the nets hold no buffers)."""
    import torch

    with torch.no_grad():
        tp = [p for p in target.parameters()]
        sp = [p for p in source.parameters()]
        torch._foreach_lerp_(tp, sp, tau)


def hard_update(target, source) -> None:
    target.load_state_dict(source.state_dict())


# -- atomic files ----------------------------------------------------------------------------


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write to a temporary file in the same folder, fsync, then os.replace: a reader (or a run
    killed mid-write) sees the old file or the new one, never half of one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())


def atomic_torch_save(obj: Any, path: str | os.PathLike) -> None:
    import torch

    buf = io.BytesIO()
    torch.save(obj, buf)
    atomic_write_bytes(path, buf.getvalue())


def torch_load(path: str | os.PathLike) -> Any:
    import torch

    return torch.load(path, map_location="cpu", weights_only=True)


# -- RNG state -------------------------------------------------------------------------------


def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """Every RNG a run draws from, in a form torch.load(weights_only=True) accepts."""
    import torch

    return {
        "numpy": json.dumps(rng.bit_generator.state),
        "python": json.dumps(random.getstate()),
        "torch": torch.get_rng_state(),
    }


def set_rng_state(rng: np.random.Generator, state: dict[str, Any]) -> None:
    import torch

    rng.bit_generator.state = json.loads(state["numpy"])
    py = json.loads(state["python"])
    random.setstate((py[0], tuple(py[1]), py[2]))
    torch.set_rng_state(state["torch"])


# -- configs ---------------------------------------------------------------------------------


def require_at_least(cfg, minimum: int, *names: str) -> None:
    """ValueError naming the first of cfg's fields `names` below `minimum`."""
    for n in names:
        if getattr(cfg, n) < minimum:
            raise ValueError(f"{n} must be >= {minimum}, got {getattr(cfg, n)}")


def config_to_dict(cfg) -> dict[str, Any]:
    return dataclasses.asdict(cfg)


def config_from_dict(cls, values: dict[str, Any], source: str = "config"):
    """cls(**defaults updated by values); an unknown key or a wrong type is a ValueError that
    names the source and the key."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs = {}
    for k, v in values.items():
        if k not in fields:
            raise ValueError(f"{source}: unknown key {k!r} for {cls.__module__}.Config (known: {', '.join(fields)})")
        default = getattr(cls(), k)
        if isinstance(default, bool) and not isinstance(v, bool):
            raise ValueError(f"{source}: key {k!r} must be true or false, got {v!r}")
        if isinstance(default, int) and not isinstance(default, bool):
            if isinstance(v, bool) or not isinstance(v, int):
                raise ValueError(f"{source}: key {k!r} must be an integer, got {v!r}")
        if isinstance(default, float):
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ValueError(f"{source}: key {k!r} must be a number, got {v!r}")
            v = float(v)
        if isinstance(default, str) and not isinstance(v, str):
            raise ValueError(f"{source}: key {k!r} must be a string, got {v!r}")
        if isinstance(default, tuple):
            if not isinstance(v, list | tuple):
                raise ValueError(f"{source}: key {k!r} must be a list, got {v!r}")
            v = tuple(v)
        kwargs[k] = v
    cfg = cls(**kwargs)
    check = getattr(cfg, "check", None)
    if check is not None:
        try:
            check()
        except ValueError as err:
            raise ValueError(f"{source}: {err}") from None
    return cfg


# -- run metadata ----------------------------------------------------------------------------


def git_commit(repo: str | os.PathLike | None = None) -> dict[str, Any]:
    repo = Path(repo) if repo else Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
        return {"git_commit": head, "git_dirty": bool(dirty)}
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": None, "git_dirty": None}


def cpu_model() -> str | None:
    """The processor's model name. One seed's run repeated on another host differed from its
    first episode with the same package versions (docs/agents.md, "Resume"); torch's CPU
    kernels, which differ between processors, are the likely cause, so the model is recorded."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


def package_versions() -> dict[str, str | None]:
    from importlib import metadata

    out: dict[str, str | None] = {"python": sys.version.split()[0], "platform": platform.platform(),
                                  "cpu": cpu_model()}
    for name in ("huauv-stack", "numpy", "torch", "gymnasium", "mujoco", "tensorboard"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def obs_normalizer(low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(offset, scale) with (obs - offset) * scale in [-1, 1] on finite bounds; identity on
    infinite ones. Fixed from the observation space, so it ships with the policy."""
    low, high = np.asarray(low, np.float64), np.asarray(high, np.float64)
    finite = np.isfinite(low) & np.isfinite(high) & (high > low)
    lo, hi = np.where(finite, low, -1.0), np.where(finite, high, 1.0)
    offset = np.where(finite, (lo + hi) / 2.0, 0.0)
    scale = np.where(finite, 2.0 / (hi - lo), 1.0)
    return offset.astype(np.float32), scale.astype(np.float32)


def save_policy(path: str | os.PathLike, params: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    """Write a policy file atomically (tmp file, then os.replace)."""
    meta = {"format": POLICY_FORMAT, **meta}
    arrays = {f"p/{k}": np.asarray(v, np.float32) for k, v in params.items()}
    arrays["meta"] = np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())
