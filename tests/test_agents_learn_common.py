"""Shared by tests/test_agents_learn_*.py (no tests here): each algorithm learns a tiny task
in the real env well above chance within a CPU minute.

The task: a 2-D reach in huauv/Nav-v0 (env1, eval mode, shaped reward, 25-step horizon). The
vehicle starts hovering at (0, 0, 2.5) facing +x; the target is 1.2 m away in the x-z plane at
an elevation drawn in [-45, 45] deg per episode; arrival (0.5 m) ends the episode. Full speed
gets there in 13-16 steps; a uniform random policy almost never does (measured here on the
same evaluation episodes).

The configs are the algorithms' own with tiny-task settings (small networks so that enough
gradient steps fit in the minute, a short discount for the 25-step horizon, faster targets);
everything else, the paper's actor-update schedule for the LSTM agents included, is default.
Slow: about 4 CPU minutes in all (outside `make test`), one file per algorithm.

Seed 0 is the test. RL on a one-minute budget varies by seed: with these settings seeds 0 and 1
gave 100% for every algorithm except DDPG-MLP seed 1 (collapsed to 0% after reaching 95% in
training) and SAC-LSTM seed 1 (100%, but 61 CPU s on a loaded machine); see docs/agents.md.
"""

import math
import time

import gymnasium as gym
import numpy as np
import torch

import huauv_stack.learn.env  # noqa: F401  registers huauv/Nav-v0
from huauv_stack.companion.policy import load_policy
from huauv_stack.learn.trainer import RunSpec, train

torch.set_num_threads(1)

HORIZON = 25
DISTANCE_M = 1.2
EVAL_EPISODES = 50
COMMON = {"gamma": 0.9, "tau": 0.02, "start_steps": 500, "batch_size": 64, "buffer_size": 50_000}
LSTM = {"lstm_hidden": 32, "hidden": [64]}
MLP = {"actor_hidden": [64, 64], "critic_hidden": [64, 64]}
TINY = {  # algorithm: (episodes, config)
    "td3-lstm": (400, {**COMMON, **LSTM}),
    "sac-lstm": (360, {**COMMON, **LSTM, "batch_size": 128}),
    "ddpg-mlp": (400, {**COMMON, **MLP}),
    "sac-mlp": (400, {**COMMON, **MLP}),
}


class Reach(gym.Wrapper):
    """The 2-D reach: the real env with the start, target and yaw set through reset options."""

    START = np.array([0.0, 0.0, 2.5])

    def __init__(self, env, distance_m: float = 1.2, max_elevation_deg: float = 45.0):
        super().__init__(env)
        self.distance_m = distance_m
        self.max_elevation_rad = math.radians(max_elevation_deg)
        self._rng = np.random.default_rng(0)

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        e = self._rng.uniform(-self.max_elevation_rad, self.max_elevation_rad)
        target = self.START + self.distance_m * np.array([math.cos(e), 0.0, math.sin(e)])
        return self.env.reset(seed=seed, options={"start": self.START, "target": target, "yaw_rad": 0.0})


MAX_ELEVATION_DEG = 45.0


def make_reach():
    return Reach(gym.make("huauv/Nav-v0", scenario="env1", task="air-water", mode="eval", reward="shaped",
                          max_steps=HORIZON), distance_m=DISTANCE_M,
                 max_elevation_deg=MAX_ELEVATION_DEG)


def success_rate(policy) -> float:
    env, rng, arrived = make_reach(), np.random.default_rng(123), 0
    for i in range(EVAL_EPISODES):
        obs, _ = env.reset(seed=10_000 + i)
        if policy is not None:
            policy.reset()
        while True:
            a = policy.act(obs) if policy is not None else rng.uniform(-1, 1, 3).astype(np.float32)
            obs, _, terminated, truncated, info = env.step(a)
            if terminated or truncated:
                arrived += bool(info["arrived"])
                break
    return arrived / EVAL_EPISODES


def check_learns(tmp_path, algo: str, seed: int = 0, **overrides) -> dict:
    """overrides: Config fields on top of TINY's, e.g. precision="bf16" (the paper-sized default's
    fast path, which "auto" does not pick at these sizes)."""
    episodes, cfg = TINY[algo]
    cfg = {**cfg, **overrides}
    chance = success_rate(None)
    c0 = time.process_time()
    r = train(RunSpec(algo=algo, seed=seed, episodes=episodes, config=cfg, checkpoint_every=10**6), tmp_path,
              make_env=make_reach, progress=False, tensorboard=False)
    cpu_s = time.process_time() - c0
    rate = success_rate(load_policy(tmp_path))  # the deterministic policy, as evaluation runs it
    print(f"{algo} seed {seed} {overrides or ''}: {r['global_step']} steps, {cpu_s:.1f} CPU s, "
          f"success {rate:.2f} (random {chance:.2f})")
    assert chance <= 0.05
    assert rate >= 0.8
    assert cpu_s < 60.0
    return {"rate": rate, "chance": chance, "cpu_s": cpu_s}
