"""Training throughput per algorithm on one core (torch.set_num_threads(1), as `huauv train`
runs by default), default (paper) hyperparameters: batch 256, the LSTM agents in their default
recurrent mode, the default precision ("auto": bf16 autocast where it pays, agents/base.py).

env_steps_per_s: rollout steps in huauv/Nav-v0 (env1, train mode), the agent acting with its
behaviour policy, no learning. grad_steps_per_s: gradient steps (critic every step, actor on
the paper's schedule) on a buffer of real transitions. projected_1500_episodes_s: 1500 episodes
of `assumed_steps_per_episode` steps (500, the step limit: an upper bound, as every episode
would time out) at one gradient step per env step, the paper's ratio. For the LSTM agents,
grad_steps_per_s_single and projected_1500_episodes_s_single give the same for mode="single"
(the authors' one-step LSTM); *_train_every_4 projects a gradient step every 4 env steps (the
bundled recipe's CPU budget). Times are this process's CPU seconds (one thread), so other jobs
on the machine do not skew them: a figure per dedicated core.

The float32 one-thread baseline (precision="float32", everything else the same) is measured in
the same run, its repetitions alternated with the default's so that machine load hits both:
grad_steps_per_s_float32, projected_1500_episodes_s_float32 and speedup_vs_float32 (the ratio of
the two projections). `cores` is the number of CPUs this process may run on; `precision` is the
one the default configuration resolves to on this CPU.
"""

from __future__ import annotations

import os
import statistics
import time

EPISODES = 1500
STEPS_PER_EPISODE = 500  # the env's step limit: the worst case
PAPER_GAZEBO_S_PER_EPISODE = 45.0


def _rollout(env, agent, buffer, steps: int, seed: int) -> float:
    obs, _ = env.reset(seed=seed)
    agent.reset_episode()
    ep, t = 0, 0
    t0 = time.process_time()
    for _ in range(steps):
        a = agent.act(obs, global_step=10**9, explore=True)  # past start_steps: the policy acts
        nxt, r, term, trunc, _ = env.step(a)
        buffer.add(obs, a, r, nxt, term, ep, t)
        obs, t = nxt, t + 1
        if term or trunc:
            ep, t = ep + 1, 0
            obs, _ = env.reset(seed=seed + ep)
            agent.reset_episode()
    return steps / (time.process_time() - t0)


def _grad_rates(agents: list, buffer, grad_steps: int, repeats: int) -> list[float]:
    """Median gradient steps per CPU second of each agent, repetitions alternated between them."""
    for agent in agents:
        agent.update(buffer, 0)  # warm-up (allocations)
    rates: list[list[float]] = [[] for _ in agents]
    for i in range(repeats):
        for agent, r in zip(agents, rates, strict=True):
            t0 = time.process_time()
            for k in range(grad_steps):
                agent.update(buffer, global_step=i * grad_steps + k)
            r.append(grad_steps / (time.process_time() - t0))
    return [statistics.median(r) for r in rates]


def _projected(env_rate: float, grad_rate: float, train_every: int = 1) -> int:
    return round(EPISODES * STEPS_PER_EPISODE * (1.0 / env_rate + 1.0 / (grad_rate * train_every)))


def run(quick: bool = False) -> dict:
    import gymnasium as gym
    import torch

    import huauv_stack.learn.env  # noqa: F401  registers huauv/Nav-v0
    from huauv_stack.learn.agents import ALGOS, algo_module, make_agent
    from huauv_stack.learn.agents.common import ReplayBuffer

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        env = gym.make("huauv/Nav-v0", scenario="env1", task="air-water", mode="train")
        od, ad = env.observation_space.shape[0], env.action_space.shape[0]
        roll_steps, fill_steps, grad_steps, repeats = (100, 400, 5, 2) if quick else (400, 2000, 30, 3)
        result: dict = {"cores": len(os.sched_getaffinity(0)), "torch_threads": 1}

        def agent_for(algo: str, **overrides):
            cfg = algo_module(algo).Config(**overrides)
            return make_agent(algo, od, ad, cfg, max_steps=EPISODES * STEPS_PER_EPISODE, seed=0,
                              obs_low=env.observation_space.low, obs_high=env.observation_space.high)

        for algo in ALGOS:
            agent, base = agent_for(algo), agent_for(algo, precision="float32")
            buffer = ReplayBuffer(fill_steps + roll_steps * repeats, od, ad)
            _rollout(env, agent, buffer, fill_steps - roll_steps * repeats, seed=0)
            env_rates = [_rollout(env, agent, buffer, roll_steps, seed=1000 * (i + 1)) for i in range(repeats)]
            env_rate = statistics.median(env_rates)
            grad_rate, base_rate = _grad_rates([agent, base], buffer, grad_steps, repeats)
            projected, base_projected = _projected(env_rate, grad_rate), _projected(env_rate, base_rate)
            result[algo] = {
                "env_steps_per_s": round(env_rate, 1),
                "grad_steps_per_s": round(grad_rate, 1),
                "projected_1500_episodes_s": projected,
                "projected_1500_episodes_s_train_every_4": _projected(env_rate, grad_rate, 4),
                "assumed_steps_per_episode": STEPS_PER_EPISODE,
                "batch_size": agent.cfg.batch_size,
                "mode": getattr(agent.cfg, "mode", "mlp"),
                "precision": agent.precision,
                "grad_steps_per_s_float32": round(base_rate, 1),
                "projected_1500_episodes_s_float32": base_projected,
                "speedup_vs_float32": round(base_projected / projected, 3),
            }
            if algo.endswith("lstm"):
                single = agent_for(algo, mode="single")
                g1 = _grad_rates([single], buffer, grad_steps, repeats)[0]
                result[algo]["grad_steps_per_s_single"] = round(g1, 1)
                result[algo]["projected_1500_episodes_s_single"] = _projected(env_rate, g1)
                result[algo]["precision_single"] = single.precision
        env.close()
        result["paper_gazebo_projected_1500_episodes_s"] = EPISODES * PAPER_GAZEBO_S_PER_EPISODE
        return result
    finally:
        torch.set_num_threads(threads)
