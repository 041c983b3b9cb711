"""Training throughput per algorithm on one core (torch.set_num_threads(1)), default (paper)
hyperparameters: batch 256, the LSTM agents in their default recurrent mode.

env_steps_per_s: rollout steps in huauv/Nav-v0 (env1, train mode), the agent acting with its
behaviour policy, no learning. grad_steps_per_s: gradient steps (critic every step, actor on
the paper's schedule) on a buffer of real transitions. projected_1500_episodes_s: 1500 episodes
of `assumed_steps_per_episode` steps (500, the step limit: an upper bound, as every episode
would time out) at one gradient step per env step, the paper's ratio. For the LSTM agents,
grad_steps_per_s_single and projected_1500_episodes_s_single give the same for mode="single"
(the authors' one-step LSTM); *_train_every_4 projects a gradient step every 4 env steps (the
bundled recipe's CPU budget). Times are this process's CPU seconds (one thread), so other jobs
on the machine do not skew them: a figure per dedicated core.
"""

from __future__ import annotations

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


def _grad_rate(agent, buffer, grad_steps: int, repeats: int) -> float:
    agent.update(buffer, 0)  # warm-up (allocations)
    rates = []
    for i in range(repeats):
        t0 = time.process_time()
        for k in range(grad_steps):
            agent.update(buffer, global_step=i * grad_steps + k)
        rates.append(grad_steps / (time.process_time() - t0))
    return statistics.median(rates)


def _projected(env_rate: float, grad_rate: float, train_every: int = 1) -> int:
    return round(EPISODES * STEPS_PER_EPISODE * (1.0 / env_rate + 1.0 / (grad_rate * train_every)))


def run(quick: bool = False) -> dict:
    import gymnasium as gym
    import torch

    import huauv_stack.learn.env  # noqa: F401  registers huauv/Nav-v0
    from huauv_stack.learn.agents import ALGOS, make_agent
    from huauv_stack.learn.agents.common import ReplayBuffer

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        env = gym.make("huauv/Nav-v0", scenario="env1", task="air-water", mode="train")
        od, ad = env.observation_space.shape[0], env.action_space.shape[0]
        roll_steps, fill_steps, grad_steps, repeats = (100, 400, 5, 2) if quick else (400, 2000, 30, 3)
        result: dict[str, dict] = {}
        for algo in ALGOS:
            agent = make_agent(algo, od, ad, max_steps=EPISODES * STEPS_PER_EPISODE, seed=0,
                               obs_low=env.observation_space.low, obs_high=env.observation_space.high)
            buffer = ReplayBuffer(fill_steps + roll_steps * repeats, od, ad)
            _rollout(env, agent, buffer, fill_steps - roll_steps * repeats, seed=0)
            env_rates = [_rollout(env, agent, buffer, roll_steps, seed=1000 * (i + 1)) for i in range(repeats)]
            env_rate = statistics.median(env_rates)
            grad_rate = _grad_rate(agent, buffer, grad_steps, repeats)
            result[algo] = {
                "env_steps_per_s": round(env_rate, 1),
                "grad_steps_per_s": round(grad_rate, 1),
                "projected_1500_episodes_s": _projected(env_rate, grad_rate),
                "projected_1500_episodes_s_train_every_4": _projected(env_rate, grad_rate, 4),
                "assumed_steps_per_episode": STEPS_PER_EPISODE,
                "batch_size": agent.cfg.batch_size,
                "mode": getattr(agent.cfg, "mode", "mlp"),
            }
            if algo.endswith("lstm"):
                from huauv_stack.learn.agents import algo_module

                single = make_agent(algo, od, ad, algo_module(algo).Config(mode="single"),
                                    max_steps=EPISODES * STEPS_PER_EPISODE, seed=0,
                                    obs_low=env.observation_space.low, obs_high=env.observation_space.high)
                g1 = _grad_rate(single, buffer, grad_steps, repeats)
                result[algo]["grad_steps_per_s_single"] = round(g1, 1)
                result[algo]["projected_1500_episodes_s_single"] = _projected(env_rate, g1)
        env.close()
        result["paper_gazebo_projected_1500_episodes_s"] = EPISODES * PAPER_GAZEBO_S_PER_EPISODE
        return result
    finally:
        torch.set_num_threads(threads)
