"""The training loop shared by the four algorithms (the paper's Algorithms 1 and 2, outer part):
episodes of env steps, each transition stored, one gradient step per env step once the random
start steps are over; logs, checkpoints, resume.

A run folder holds:
  config.json     everything that defines the run: algorithm, its full Config, env id and
                  options, seed, episodes, max_steps, git commit, package versions
  progress.csv    one row per episode (reward, length, goals, success, rolling rates, steps/s)
  tb/             TensorBoard event files (the same figures, and the losses)
  checkpoint.pt   written atomically every `checkpoint_every` episodes and at the end:
                  networks, optimisers, replay buffer, RNG states, episode and step counters
  policy.npz      the current actor as a numpy policy (huauv_stack.learn.agents.load_policy)
  policies/       the actor at every checkpoint, episode_NNNNN.npz (to select one by evaluation)

Episode e is reset with seed derived from (seed, e), and every RNG the learner draws from is in
the checkpoint, so a resumed run repeats exactly what the uninterrupted run would have done.
"""

from __future__ import annotations

import csv
import json
import os
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from huauv_stack.companion.policy import POLICY_FILE
from huauv_stack.learn.agents import algo_module
from huauv_stack.learn.agents.common import (
    ReplayBuffer,
    atomic_torch_save,
    atomic_write_json,
    config_from_dict,
    config_to_dict,
    git_commit,
    package_versions,
    torch_load,
)
from huauv_stack.learn.imitation import (
    COPY_EPISODE_OFFSET,
    ImitationConfig,
    demonstrator_input,
    make_demonstrator,
    noisy,
    relabelled_copies,
)

CHECKPOINT = "checkpoint.pt"
CONFIG = "config.json"
PROGRESS = "progress.csv"
SNAPSHOTS = "policies"  # policies/episode_NNNNN.npz: the policy at each checkpoint
CKPT_FORMAT = "huauv-checkpoint/1"
PRE_PRECISION_RUNS = "float32"  # what runs saved before Config.precision existed trained in
WINDOW = 100  # episodes in the rolling success rate and mean reward
CSV_FIELDS = (
    "episode", "global_step", "length", "reward", "goals", "success", "collided", "truncated",
    "success_rate", "reward_mean", "steps_per_s", "wall_s", "q_loss", "actor_loss",
)


class RunError(ValueError):
    """A run folder that cannot be started or resumed as asked (message names the folder)."""


def episode_seed(seed: int, episode: int) -> int:
    return int(np.random.SeedSequence([int(seed), int(episode)]).generate_state(1)[0])


@dataclass
class RunSpec:
    """What config.json records; a resumed run must match it."""

    algo: str
    seed: int
    episodes: int
    env_id: str = "huauv/Nav-v0"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)
    checkpoint_every: int = 50
    demos: int = 0  # demonstrator episodes whose transitions prefill the replay buffer before training
    imitation: dict[str, Any] = field(default_factory=dict)  # agents.imitation.ImitationConfig overrides
    init: str = ""  # a run folder (or its checkpoint.pt) whose learner state this run starts from

    def key(self) -> dict[str, Any]:
        """The fields that define the learning run (checkpoint_every may change on resume)."""
        key = {
            "algo": self.algo, "seed": self.seed, "episodes": self.episodes,
            "env_id": self.env_id, "env_kwargs": self.env_kwargs, "config": self.config,
            "demos": self.demos,
        }
        if self.imitation:  # absent from runs that use none (and from runs saved before it existed)
            key["imitation"] = self.imitation
        if self.init:
            key["init"] = self.init
        return json.loads(json.dumps(key))


DEMO_EPISODE_BASE = 1_000_000_000  # episode ids (and seed indices) of demonstration episodes


def prefill_with_demonstrations(env, buffer: ReplayBuffer, episodes: int, seed: int,
                                imitation: ImitationConfig | None = None,
                                labelled: ReplayBuffer | None = None, progress: bool = False) -> int:
    """Roll out the demonstrator in the training env; store the executed transitions in
    `buffer` (off-policy learning from demonstrations) and, when given, the same states with
    the demonstrator's noise-free action in `labelled`. Returns the env steps taken."""
    imitation = imitation or ImitationConfig()
    expert, steps = make_demonstrator(imitation.demonstrator), 0
    noise_rng = np.random.default_rng([int(seed), DEMO_EPISODE_BASE])
    from tqdm import tqdm

    for i in tqdm(range(episodes), desc="demonstrations", unit="ep", disable=not progress, dynamic_ncols=True):
        ep = DEMO_EPISODE_BASE + i
        obs, info = env.reset(seed=episode_seed(seed, ep))
        expert.reset()
        t, terminated, truncated, states = 0, False, False, []
        while not (terminated or truncated):
            ctx = demonstrator_input(expert, env, info)
            label = expert.act(obs, ctx)
            action = noisy(label, imitation.action_noise, noise_rng)
            next_obs, reward, terminated, truncated, info = env.step(action)
            buffer.add(obs, action, reward, next_obs, terminated, ep, t)
            if labelled is not None:
                labelled.add(obs, label, reward, next_obs, terminated, ep, t)
                if imitation.copies:
                    states.append((obs, ctx))
            obs, t = next_obs, t + 1
        add_relabelled_copies(labelled, imitation, states, seed, ep, expert)
        steps += t
    return steps


def add_relabelled_copies(labelled: ReplayBuffer | None, imit: ImitationConfig, states: list, seed: int,
                          episode: int, expert) -> None:
    """After an episode: its labelled states' relabelled copies (imitation.relabelled_copies), as
    one run of consecutive steps of their own episode id, so that the episode's own windows stay
    whole."""
    if labelled is None or not imit.copies or not states:
        return
    copies = relabelled_copies(expert, states, imit, seed, episode)
    for t, (obs, label) in enumerate(copies):
        labelled.add(obs, label, 0.0, obs, False, COPY_EPISODE_OFFSET + episode, t)


def pretrain_actor(agent, steps: int, progress: bool) -> float:
    """Behaviour cloning on the labelled buffer: `steps` actor-only gradient steps; returns
    the mean loss of the last 100."""
    from tqdm import tqdm

    recent: deque[float] = deque(maxlen=100)
    for _ in tqdm(range(steps), desc="behaviour cloning", unit="step", disable=not progress, dynamic_ncols=True):
        recent.append(agent.bc_step())
    return float(np.mean(recent)) if recent else float("nan")


def init_learner(agent, source: str | os.PathLike) -> None:
    """Start from another run's learner (networks, optimisers, RNGs): fine-tuning, e.g. the
    paper's Table II models trained in env1 and then in env2. The replay buffer starts empty."""
    path = Path(source)
    path = path / CHECKPOINT if path.is_dir() else path
    if not path.is_file():
        raise RunError(f"--init {source}: no training checkpoint at {path}")
    ck = torch_load(path)
    if ck.get("format") != CKPT_FORMAT:
        raise RunError(f"--init {source}: {path} is not a training checkpoint")
    try:
        agent.load_state_dict(ck["agent"])
    except (ValueError, RuntimeError, KeyError) as err:
        raise RunError(f"--init {source}: cannot start from it: {str(err).splitlines()[0]}") from None


def _episode_limit(env) -> int:
    cfg = getattr(env.unwrapped, "cfg", None)
    if cfg is not None and getattr(cfg, "max_steps", None):
        return int(cfg.max_steps)
    if env.spec is not None and env.spec.max_episode_steps:
        return int(env.spec.max_episode_steps)
    return 500


def read_spec(out: str | os.PathLike) -> dict[str, Any]:
    with open(Path(out) / CONFIG) as f:
        saved = json.load(f)
    if saved.get("imitation"):  # fields added since the run was saved take their defaults: its behaviour
        imit = config_from_dict(ImitationConfig, saved["imitation"], source=f"{Path(out) / CONFIG} imitation")
        saved["imitation"] = json.loads(json.dumps(config_to_dict(imit)))
    return saved


def train(
    spec: RunSpec,
    out: str | os.PathLike,
    make_env: Callable[[], Any] | None = None,
    resume: bool = False,
    progress: bool = True,
    tensorboard: bool = True,
    argv: list[str] | None = None,
) -> dict[str, Any]:
    """Run (or resume) a training run into folder `out`; returns a summary dict."""
    out = Path(out)
    ckpt_path = out / CHECKPOINT
    mod = algo_module(spec.algo)
    saved_config = read_spec(out).get("config", {}) if resume and (out / CONFIG).exists() else None
    if saved_config is not None and "precision" not in saved_config and "precision" not in spec.config:
        # a run started before the precision field trained in float32, and goes on in float32
        spec.config = {**spec.config, "precision": PRE_PRECISION_RUNS}
    cfg = config_from_dict(mod.Config, spec.config, source=f"{spec.algo} config")
    spec.config = config_to_dict(cfg)
    imit = config_from_dict(ImitationConfig, spec.imitation, source="imitation config")
    if spec.imitation:
        spec.imitation = config_to_dict(imit)
    if make_env is None:
        import gymnasium as gym

        if spec.env_id.startswith("huauv/"):
            import huauv_stack.learn.env  # noqa: F401  registers huauv/Nav-v0

        def make_env():
            return gym.make(spec.env_id, **spec.env_kwargs)

    if (out / CONFIG).exists():
        saved = read_spec(out)
        if "precision" not in saved.get("config", {"precision": None}):
            saved["config"] = {**saved["config"], "precision": PRE_PRECISION_RUNS}
        if not resume:
            raise RunError(f"{out}: already holds a run (pass --resume to continue it, or choose another --out)")
        defaults = {"demos": 0, "imitation": {}, "init": ""}
        diffs = [k for k, v in {**defaults, **spec.key()}.items() if saved.get(k, defaults.get(k)) != v]
        if diffs:
            raise RunError(f"{out}: --resume with different {', '.join(diffs)} than the saved run")
    elif resume and ckpt_path.exists():
        raise RunError(f"{out}: has a checkpoint but no {CONFIG}")

    env = make_env()
    obs_dim = int(np.prod(env.observation_space.shape))
    act_dim = int(np.prod(env.action_space.shape))
    limit = _episode_limit(env)
    max_steps = spec.episodes * limit  # the paper's max_steps in policy_freq(t)
    agent = mod.Agent(obs_dim, act_dim, cfg, max_steps=max_steps, seed=spec.seed,
                      obs_low=env.observation_space.low, obs_high=env.observation_space.high)
    buffer = ReplayBuffer(cfg.buffer_size, obs_dim, act_dim)
    labelled = ReplayBuffer(cfg.buffer_size, obs_dim, act_dim) if imit.labelled else None
    if labelled is not None:
        agent.use_demonstrations(labelled, imit.bc_weight, imit.q_weight, imit.scramble_features, imit.bc_loss)
    expert = make_demonstrator(imit.demonstrator) if imit.dagger else None
    bc_loss = None
    recent_success: deque[float] = deque(maxlen=WINDOW)
    recent_reward: deque[float] = deque(maxlen=WINDOW)
    start_episode, global_step, wall_before, demo_steps = 0, 0, 0.0, 0

    if resume and ckpt_path.exists():
        ck = torch_load(ckpt_path)
        if ck.get("format") != CKPT_FORMAT:
            raise RunError(f"{ckpt_path}: not a training checkpoint")
        agent.load_state_dict(ck["agent"])
        buffer.load_state_dict(ck["buffer"])
        if labelled is not None:
            labelled.load_state_dict(ck["labelled"])
        start_episode, global_step = int(ck["episode"]), int(ck["global_step"])
        recent_success.extend(ck["recent_success"])
        recent_reward.extend(ck["recent_reward"])
        wall_before = float(ck["wall_s"])
        demo_steps = int(ck.get("demo_steps", 0))
        resumed = True
    else:
        resumed = False
        out.mkdir(parents=True, exist_ok=True)
        if (out / "tb").is_dir():  # a run killed before its first checkpoint starts over
            import shutil

            shutil.rmtree(out / "tb")
        meta = {**spec.key(), "checkpoint_every": spec.checkpoint_every, "max_steps": max_steps,
                "episode_limit": limit, "obs_dim": obs_dim, "act_dim": act_dim,
                "train_precision": agent.precision,  # what the config's precision resolved to on this CPU
                **git_commit(), "versions": package_versions(), "argv": argv,
                "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        if spec.init:
            init_learner(agent, spec.init)
        atomic_write_json(out / CONFIG, meta)
        t_prep = time.perf_counter()  # demonstrations and cloning count in the run's wall time
        if spec.demos:
            demo_steps = prefill_with_demonstrations(env, buffer, spec.demos, spec.seed, imit, labelled, progress)
        if imit.bc_steps:
            if labelled is None or len(labelled) == 0:
                raise RunError(f"{out}: imitation bc_steps = {imit.bc_steps} needs demonstrations (--demos N)")
            bc_loss = pretrain_actor(agent, imit.bc_steps, progress)
        wall_before = time.perf_counter() - t_prep

    run_meta = {"algo": spec.algo, "seed": spec.seed, "env_id": spec.env_id, "env_kwargs": spec.env_kwargs}

    # progress.csv holds exactly the episodes the checkpoint has seen (a killed run may have
    # written rows past its last checkpoint: they are dropped, and will be written again)
    csv_path = out / PROGRESS
    rows = []
    if resumed and csv_path.exists():
        with open(csv_path, newline="") as f:
            rows = [r for r in csv.DictReader(f) if int(r["episode"]) <= start_episode]
    with open(csv_path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        w.writeheader()
        w.writerows(rows)
    csv_file = open(csv_path, "a", newline="")  # noqa: SIM115 (closed in finally)
    writer = csv.DictWriter(csv_file, fieldnames=CSV_FIELDS)

    tb = None
    if tensorboard:
        from torch.utils.tensorboard import SummaryWriter

        tb = SummaryWriter(str(out / "tb"), purge_step=global_step if resumed else None)

    def checkpoint(episode: int, wall_s: float) -> None:
        atomic_torch_save({
            "format": CKPT_FORMAT, "episode": episode, "global_step": global_step, "wall_s": wall_s,
            "demo_steps": demo_steps,
            "agent": agent.state_dict(), "buffer": buffer.state_dict(),
            **({"labelled": labelled.state_dict()} if labelled is not None else {}),
            "recent_success": list(recent_success), "recent_reward": list(recent_reward),
        }, ckpt_path)
        meta = {**run_meta, "episode": episode, "global_step": global_step}
        agent.export_policy(out / POLICY_FILE, meta)
        # every checkpoint's policy is kept, so that one can be chosen by evaluation afterwards
        agent.export_policy(out / SNAPSHOTS / f"episode_{episode:05d}.npz", meta)

    from tqdm import tqdm

    bar = tqdm(total=spec.episodes, initial=start_episode, unit="ep", disable=not progress, dynamic_ncols=True)
    t_start = time.perf_counter()
    logs: dict[str, float] = {}
    episode = start_episode
    try:
        for episode in range(start_episode, spec.episodes):
            obs, info = env.reset(seed=episode_seed(spec.seed, episode))
            agent.reset_episode()
            if expert is not None:
                expert.reset()
            t_ep = time.perf_counter()
            ep_reward, goals, t, states = 0.0, 0, 0, []
            terminated = truncated = False
            while not (terminated or truncated):
                action = agent.act(obs, global_step, explore=True)
                ctx = demonstrator_input(expert, env, info) if expert is not None else None
                label = expert.act(obs, ctx) if expert is not None else None
                next_obs, reward, terminated, truncated, info = env.step(action)
                buffer.add(obs, action, reward, next_obs, terminated, episode, t)
                if label is not None:
                    labelled.add(obs, label, reward, next_obs, terminated, episode, t)
                    if imit.copies:
                        states.append((obs, ctx))
                if "goals_reached" in info:
                    goals = int(info["goals_reached"])
                elif info.get("is_success") or info.get("arrived"):
                    goals += 1
                ep_reward += float(reward)
                obs = next_obs
                t += 1
                global_step += 1
                if global_step > cfg.start_steps:
                    logs = agent.update(buffer, global_step) or logs
            add_relabelled_copies(labelled, imit, states, spec.seed, episode, expert)
            for _ in range(imit.bc_steps_per_episode if labelled is not None and len(labelled) else 0):
                agent.bc_step()
            ep_s = time.perf_counter() - t_ep
            success = float(goals > 0)
            recent_success.append(success)
            recent_reward.append(ep_reward)
            wall = wall_before + time.perf_counter() - t_start
            row = {
                "episode": episode + 1, "global_step": global_step, "length": t, "reward": round(ep_reward, 4),
                "goals": goals, "success": int(success), "collided": int(bool(info.get("collided", terminated))),
                "truncated": int(bool(truncated)), "success_rate": round(float(np.mean(recent_success)), 4),
                "reward_mean": round(float(np.mean(recent_reward)), 4), "steps_per_s": round(t / max(ep_s, 1e-9), 1),
                "wall_s": round(wall, 2), "q_loss": logs.get("q_loss", ""), "actor_loss": logs.get("actor_loss", ""),
            }
            writer.writerow(row)
            csv_file.flush()
            if tb is not None:
                for k in ("reward", "length", "goals", "success_rate", "reward_mean", "steps_per_s"):
                    tb.add_scalar(f"episode/{k}", row[k], global_step)
                for k, v in logs.items():
                    tb.add_scalar(f"train/{k}", v, global_step)
            bar.set_postfix(R=f"{ep_reward:.0f}", succ=f"{row['success_rate']:.0%}", sps=f"{row['steps_per_s']:.0f}")
            bar.update(1)
            done_eps = episode + 1
            if done_eps % spec.checkpoint_every == 0 or done_eps == spec.episodes:
                if tb is not None:
                    tb.flush()
                checkpoint(done_eps, wall)
    finally:
        bar.close()
        csv_file.close()
        if tb is not None:
            tb.close()
        env.close()
    return {
        "out": str(out),
        "episodes": spec.episodes,
        "global_step": global_step,
        "buffer_size": len(buffer),
        "success_rate": float(np.mean(recent_success)) if recent_success else 0.0,
        "reward_mean": float(np.mean(recent_reward)) if recent_reward else 0.0,
        "wall_s": wall_before + time.perf_counter() - t_start,
        "resumed_from": start_episode if resumed else None,
        "bc_pretrain_loss": bc_loss,
        "demo_steps": demo_steps,  # env steps of the demonstrations, besides global_step
    }
