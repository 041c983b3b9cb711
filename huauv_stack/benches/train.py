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


# -- the levers measured for issue 13 (docs/performance.md, training) ---------------------------
# python -m huauv_stack.benches.train levers   prints one JSON object: CPU ms per gradient step


def _synthetic_buffer(od: int, ad: int, n: int = 5000):
    import numpy as np

    from huauv_stack.learn.agents.common import ReplayBuffer

    rng = np.random.default_rng(0)
    buf = ReplayBuffer(n, od, ad)
    for i in range(n):
        buf.add(rng.uniform(-1, 1, od), rng.uniform(-1, 1, ad), rng.normal(), rng.uniform(-1, 1, od), False,
                i // 200, i % 200)
    return buf


def _compiled_single_td3_ms(agent, buffer, steps: int) -> dict:
    """torch.compile (inductor, fullgraph) of a single-mode TD3-LSTM step's target, critic loss
    and actor loss (dynamo refuses modules holding an nn.LSTM, so the weights go in as tensors),
    against the same functions eagerly: compile seconds and CPU ms per step (actor every 3)."""
    import torch
    import torch.nn.functional as F

    from huauv_stack.learn.agents.common import soft_update

    c = agent.cfg

    def params(net):
        out = net.q if hasattr(net, "q") else net.mean
        return (net.lstm.weight_ih_l0, net.lstm.bias_ih_l0, net.lstm.bias_hh_l0, net.body[0].weight,
                net.body[0].bias, out.weight, out.bias)

    def cell(x, p):
        i, _f, g, o = F.linear(x, p[0], p[1] + p[2]).chunk(4, dim=-1)
        return torch.sigmoid(o) * torch.tanh(torch.sigmoid(i) * torch.tanh(g))

    def critic(p, x, a):
        return F.linear(torch.relu(F.linear(torch.cat([cell(x, p), a], -1), p[3], p[4])), p[5], p[6])

    def actor(p, x):
        return torch.tanh(F.linear(torch.relu(F.linear(cell(x, p), p[3], p[4])), p[5], p[6]))

    def target(pa, p1, p2, nxt, rew, done, noise):
        a2 = (actor(pa, nxt) + noise).clamp(-1, 1)
        return rew + c.gamma * (1 - done) * torch.min(critic(p1, nxt, a2), critic(p2, nxt, a2))

    def closs(p1, p2, obs, act, y):
        return ((critic(p1, obs, act) - y) ** 2 + (critic(p2, obs, act) - y) ** 2).mean()

    def aloss(pa, p1, obs):
        return -critic(p1, obs, actor(pa, obs)).mean()

    nets = [params(agent.nets[k]) for k in ("actor", "q1", "q2", "actor_t", "q1_t", "q2_t")]
    out = {}
    for name in ("eager", "compiled"):
        fns = (target, closs, aloss)
        if name == "compiled":
            fns = tuple(torch.compile(f, fullgraph=True, dynamic=False) for f in fns)
        tgt, cl, al = fns

        def step(k, tgt=tgt, cl=cl, al=al):
            s = buffer.sample(c.batch_size, agent.rng)
            obs, nxt = agent._norm(s["obs"]), agent._norm(s["next_obs"])
            act = torch.from_numpy(s["act"])
            rew, done = torch.from_numpy(s["rew"])[:, None], torch.from_numpy(s["done"])[:, None]
            noise = (torch.randn(act.shape, generator=agent.gen) * c.policy_noise).clamp(-c.noise_clip, c.noise_clip)
            with torch.no_grad():
                y = tgt(nets[3], nets[4], nets[5], nxt, rew, done, noise)
            agent.descend(agent.q_opt, cl(nets[1], nets[2], obs, act, y))
            if k % 3 == 0:
                agent.q1.requires_grad_(False)
                agent.descend(agent.actor_opt, al(nets[0], nets[1], obs))
                agent.q1.requires_grad_(True)
                for t, src in (("actor_t", "actor"), ("q1_t", "q1"), ("q2_t", "q2")):
                    soft_update(agent.nets[t], agent.nets[src], c.tau)

        t0 = time.perf_counter()
        for k in range(6):
            step(k)
        warm = time.perf_counter() - t0
        reps = []
        for _ in range(3):
            c0 = time.process_time()
            for k in range(steps):
                step(k)
            reps.append((time.process_time() - c0) / steps * 1e3)
        out[f"{name}_ms"] = round(statistics.median(reps), 2)
        if name == "compiled":
            out["compile_and_warmup_s"] = round(warm, 1)
    return out


def levers(steps: int = 30) -> dict:
    """CPU ms per gradient step (one thread, batch 256 unless tiny) of each configuration:
    Adam's default (foreach) against fused, float32 against bf16 autocast, the paper's sizes and
    the tiny reach tests' sizes, and torch.compile of the single-mode TD3-LSTM step."""
    import torch

    from huauv_stack.learn.agents import algo_module, make_agent

    torch.set_num_threads(1)
    od, ad = 26, 3
    buf = _synthetic_buffer(od, ad)

    def ms(agents):
        return [round(1e3 / r, 2) for r in _grad_rates(agents, buf, steps, 3)]

    def agent(algo, unfused=False, **over):
        a = make_agent(algo, od, ad, algo_module(algo).Config(**over), max_steps=EPISODES * STEPS_PER_EPISODE)
        if unfused:  # torch's default Adam, the implementation before issue 13
            for opt in a.optims.values():
                opt.param_groups[0]["fused"] = None
                opt.defaults["fused"] = None
        return a

    tiny = {"td3-lstm": {"lstm_hidden": 32, "hidden": (64,), "batch_size": 64},
            "sac-lstm": {"lstm_hidden": 32, "hidden": (64,), "batch_size": 128},
            "ddpg-mlp": {"actor_hidden": (64, 64), "critic_hidden": (64, 64), "batch_size": 64},
            "sac-mlp": {"actor_hidden": (64, 64), "critic_hidden": (64, 64), "batch_size": 64}}
    out: dict = {"cores": len(os.sched_getaffinity(0)), "torch_threads": 1, "steps_per_rep": steps}
    for algo in ("td3-lstm", "sac-lstm", "ddpg-mlp", "sac-mlp"):
        modes = ({"recurrent": {}, "single": {"mode": "single"}} if algo.endswith("lstm") else {"mlp": {}})
        for mode, over in modes.items():
            f32_adam, f32, b16 = ms([agent(algo, True, precision="float32", **over),
                                     agent(algo, precision="float32", **over), agent(algo, precision="bf16", **over)])
            out[f"{algo} {mode}"] = {"float32_default_adam_ms": f32_adam, "float32_fused_adam_ms": f32,
                                     "bf16_fused_adam_ms": b16}
        t32, t16 = ms([agent(algo, precision="float32", **tiny[algo]), agent(algo, precision="bf16", **tiny[algo])])
        out[f"{algo} tiny"] = {"float32_fused_adam_ms": t32, "bf16_fused_adam_ms": t16}
    single = agent("td3-lstm", mode="single")
    out["td3-lstm single torch.compile"] = _compiled_single_td3_ms(single, buf, steps)
    out["twin critic layer 256x131 -> 256, us"] = _twin_matmul_us()
    out["two critics forward+backward, wall ms"] = _critics_in_threads_ms()
    out["td3-lstm two torch threads, wall ms"] = {
        mode: _wall_ms_threads(agent("td3-lstm", **over), buf, steps)
        for mode, over in (("recurrent", {}), ("single", {"mode": "single"}))}
    out["td3-lstm single, env step in a thread beside the gradient step, wall ms per env step"] = _overlap_ms()
    return out


def _timed_us(fn, n: int = 200) -> float:
    for _ in range(10):
        fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return round((time.perf_counter() - t0) / n * 1e6, 1)


def _twin_matmul_us() -> dict:
    """The twin critics' dense layer as one batched matmul against two addmm, float32."""
    import torch
    import torch.nn.functional as F

    x, w, b = torch.randn(2, 256, 131), torch.randn(2, 256, 131), torch.randn(2, 256)
    return {"baddbmm": _timed_us(lambda: torch.baddbmm(b[:, None], x, w.transpose(1, 2))),
            "two_addmm": _timed_us(lambda: [F.linear(x[i], w[i], b[i]) for i in range(2)])}


def _critics_in_threads_ms() -> dict:
    """Q1 and Q2 forward + backward (paper sizes) one after the other, or Q2 on a second Python
    thread (torch releases the GIL inside its kernels), wall ms."""
    from concurrent.futures import ThreadPoolExecutor

    import torch

    from huauv_stack.learn.agents.networks import Critic

    out = {}
    with ThreadPoolExecutor(1) as pool:
        for mode, (b, t, bf16) in (("recurrent", (64, 8, True)), ("single", (256, 1, False))):
            q1, q2 = Critic(26, 3, (256,), 128), Critic(26, 3, (256,), 128)
            obs, act, y = torch.randn(b, t, 26), torch.randn(b, t, 3), torch.randn(b, t, 1)

            def work(q, obs=obs, act=act, y=y, bf16=bf16):
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                    ((q(obs, act) - y) ** 2).mean().backward()

            def serial(q1=q1, q2=q2, work=work):
                work(q1)
                work(q2)

            def threaded(q1=q1, q2=q2, work=work):
                f = pool.submit(work, q2)
                work(q1)
                f.result()

            out[mode] = {"serial": round(_timed_us(serial, 50) / 1e3, 2),
                         "threaded": round(_timed_us(threaded, 50) / 1e3, 2)}
    return out


def _wall_ms_threads(agent, buffer, steps: int) -> dict:
    import itertools

    import torch

    out, clock = {}, itertools.count()
    for n in (1, 2):
        torch.set_num_threads(n)
        out[f"threads_{n}"] = round(_timed_us(lambda: agent.update(buffer, next(clock)), steps) / 1e3, 2)
    torch.set_num_threads(1)
    return out


def _overlap_ms(steps: int = 200) -> dict:
    """A single-mode TD3-LSTM learning in the real env: act, env step, store, gradient step, one
    after the other; or the env step on a second thread while the gradient step runs (the
    kernel's ctypes call releases the GIL). Wall ms per env step, median of 3."""
    from concurrent.futures import ThreadPoolExecutor

    import gymnasium as gym

    import huauv_stack.learn.env  # noqa: F401  registers huauv/Nav-v0
    from huauv_stack.learn.agents import algo_module, make_agent
    from huauv_stack.learn.agents.common import ReplayBuffer

    env = gym.make("huauv/Nav-v0", scenario="env1", task="air-water", mode="train")
    od, ad = env.observation_space.shape[0], env.action_space.shape[0]
    agent = make_agent("td3-lstm", od, ad, algo_module("td3-lstm").Config(mode="single"), max_steps=10**6,
                       obs_low=env.observation_space.low, obs_high=env.observation_space.high)
    buf = ReplayBuffer(10_000, od, ad)
    _rollout(env, agent, buf, 400, seed=0)
    pool = ThreadPoolExecutor(1)

    def run(overlap: bool, seed: int) -> float:
        obs, _ = env.reset(seed=seed)
        agent.reset_episode()
        ep, t = seed, 0
        t0 = time.perf_counter()
        for k in range(steps):
            a = agent.act(obs, global_step=10**9)
            if overlap:
                fut = pool.submit(env.step, a)
                agent.update(buf, k)
                nxt, r, term, trunc, _ = fut.result()
            else:
                nxt, r, term, trunc, _ = env.step(a)
            buf.add(obs, a, r, nxt, term, ep, t)
            if not overlap:
                agent.update(buf, k)
            obs, t = nxt, t + 1
            if term or trunc:
                ep, t = ep + 1, 0
                obs, _ = env.reset(seed=ep)
                agent.reset_episode()
        return (time.perf_counter() - t0) / steps * 1e3

    res: dict[str, list[float]] = {"serial": [], "overlapped": []}
    for i in range(3):
        res["serial"].append(run(False, 100 + i))
        res["overlapped"].append(run(True, 200 + i))
    pool.shutdown()
    env.close()
    return {k: round(statistics.median(v), 2) for k, v in res.items()}


if __name__ == "__main__":
    import json
    import sys

    if sys.argv[1:] != ["levers"]:
        raise SystemExit("usage: python -m huauv_stack.benches.train levers")
    print(json.dumps(levers()))
