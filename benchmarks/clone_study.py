"""How well can a learner copy the demonstrator at all? DAgger rounds without any RL (issue 16).

    .venv/bin/python benchmarks/clone_study.py --algo ddpg-mlp [--demos 200] [--rounds 4] \
        [--episodes-per-round 50] [--bc-steps 40000] [--bc-steps-per-round 20000] [--eval 40]

The bundled students score about half their demonstrator's successes, on the training
scenarios as on unseen ones (docs/results_seeds.md), so the question is the copy itself, not
generalization. This isolates it: the recipe's training env (env1 plus the first 200 `train`
scenarios, 70 % of first goals on the task line, wind), `--demos` noisy (DART) demonstrations of
`--demonstrator`, `--bc-steps` actor-only cloning steps, then `--rounds` DAgger rounds. Each
round flies the learner `--episodes-per-round` episodes (its own deterministic actions),
labels every visited state with the demonstrator's action, and clones `--bc-steps-per-round`
more steps on everything labelled so far. The critics are never trained.

After the demonstrations and after every round it prints, and writes to OUT/study.json:
- `on_policy_mse`: the learner's squared action error (forward, vertical, yaw; policy units)
  on the states it visited itself in the round, before it trains on them (the DAgger error);
- `holdout_mse`: the same error on `--holdout` demonstrations that were never trained on (the
  demonstrator's own noisy states): the copy's generalization, apart from DAgger's shift; in
  the JSON also split into air (lidar live) and underwater (sonar live) states;
- `stop_miss`: the share of the visited states where the demonstrator stops (forward label
  < -0.5) and the learner goes (forward > 0.5), the error that flies into obstacles;
- successes on the first `--eval` scenarios of the `train` suite (seen in training) and of the
  `validation` suite, both tasks, one trial each, EKF in the loop, beside the demonstrator's.
The policy of each round is OUT/round_K.npz (a policy file `huauv eval --policy` takes, except
with `--context`: the learner then reads 28 inputs, the observation plus the vehicle's altitude
and live range sensor, which the demonstrator reads and the 26-d observation lacks).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from huauv_stack.learn.agents import make_agent  # noqa: E402
from huauv_stack.learn.agents.common import ReplayBuffer  # noqa: E402
from huauv_stack.learn.env import NavEnv, nav_context  # noqa: E402
from huauv_stack.learn.evaluation import run_trial, write_suite_scenarios  # noqa: E402
from huauv_stack.learn.imitation import ImitationConfig, make_demonstrator  # noqa: E402
from huauv_stack.learn.trainer import episode_seed, prefill_with_demonstrations, pretrain_actor  # noqa: E402

TASKS = ("air-water", "water-air")
STUDY_EPISODE_BASE = 2_000_000_000  # episode ids (and seed indices) of the DAgger rounds
HOLDOUT_EPISODE_BASE = 3_000_000_000  # seed indices of the held-out demonstrations


class WithContext(gym.Wrapper):
    """The observation plus what the vehicle knows about itself (huauv_stack.companion.bba's
    NavContext): altitude above the water surface (m, clipped to [-3, 5]) and whether the sonar
    is the live range sensor (1) or the LIDAR (0). The BBA's indices into the observation stay."""

    def __init__(self, env):
        super().__init__(env)
        low, high = env.observation_space.low, env.observation_space.high
        self.observation_space = gym.spaces.Box(np.append(low, [-3.0, 0.0]).astype(np.float32),
                                                np.append(high, [5.0, 1.0]).astype(np.float32))

    def _with(self, obs, info):
        ctx = nav_context(self.env, info)
        extra = [float(np.clip(ctx.altitude_m, -3.0, 5.0)), float(ctx.range_sensor == "sonar")]
        return np.append(obs, extra).astype(np.float32)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return self._with(obs, info), info

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        return self._with(obs, info), r, term, trunc, info


def suite_successes(policy: str, paths: list[Path]) -> int:
    return sum(run_trial(policy, str(p), task, 0, "ekf").success for p in paths for task in TASKS)


_EVAL_ENVS: dict = {}


def learner_successes(agent, paths: list[Path], context: bool) -> int:
    """The learner flying each scenario and task once, as run_trial flies a policy file (trial
    seed 0, EKF, wind, sensor noise), with the context inputs when the learner has them."""
    wins = 0
    for p in paths:
        for task in TASKS:
            key = (str(p), task, context)
            if key not in _EVAL_ENVS:
                env = NavEnv(scenario=str(p), task=task, mode="eval", localization="ekf", wind=True, sensor_noise=True)
                _EVAL_ENVS[key] = WithContext(env) if context else env
            env = _EVAL_ENVS[key]
            obs, info = env.reset(seed=0)
            agent.reset_episode()
            terminated = truncated = False
            while not (terminated or truncated):
                obs, _r, terminated, truncated, info = env.step(agent.act(obs, 10**9, explore=False))
            wins += int(info["arrived"])
    return wins


def dagger_round(env, agent, expert, labelled: ReplayBuffer, episodes: int, seed: int, first_ep: int) -> dict:
    """Fly the learner `episodes` episodes; label every visited state; the learner's errors."""
    err, stops, misses, n = np.zeros(3), 0, 0, 0
    for i in range(episodes):
        ep = STUDY_EPISODE_BASE + first_ep + i
        obs, info = env.reset(seed=episode_seed(seed, ep))
        agent.reset_episode()
        expert.reset()
        t, terminated, truncated = 0, False, False
        while not (terminated or truncated):
            action = agent.act(obs, 10**9, explore=False)
            label = expert.act(obs, nav_context(env, info))
            err += (action - label) ** 2
            stop = label[0] < -0.5
            stops += int(stop)
            misses += int(stop and action[0] > 0.5)
            n += 1
            next_obs, reward, terminated, truncated, info = env.step(action)
            labelled.add(obs, label, reward, next_obs, terminated, ep, t)
            obs, t = next_obs, t + 1
    return {"states": n, "on_policy_mse": [round(float(e), 4) for e in err / max(n, 1)],
            "stop_states": stops, "stop_miss": round(misses / max(stops, 1), 4)}


def holdout_episodes(env, expert, episodes: int, seed: int, noise: float) -> list[tuple]:
    """Demonstrations never trained on (their own seeds): each episode's observations, labels
    and whether the sonar (underwater) was the live range sensor."""
    rng = np.random.default_rng([seed, HOLDOUT_EPISODE_BASE])
    out = []
    for i in range(episodes):
        obs, info = env.reset(seed=episode_seed(seed, HOLDOUT_EPISODE_BASE + i))
        expert.reset()
        xs, ys, sonar, terminated, truncated = [], [], [], False, False
        while not (terminated or truncated):
            ctx = nav_context(env, info)
            label = expert.act(obs, ctx)
            xs.append(obs)
            ys.append(label)
            sonar.append(ctx.range_sensor == "sonar")
            action = np.clip(label + rng.normal(0.0, noise, label.shape), -1.0, 1.0).astype(np.float32)
            obs, _r, terminated, truncated, info = env.step(action)
        out.append((np.array(xs), np.array(ys), np.array(sonar)))
    return out


def holdout_mse(agent, episodes: list[tuple]) -> dict[str, list[float]]:
    """The learner's squared action error per dimension on the held-out demonstrations, each
    episode replayed from its start (a recurrent learner keeps its window): in all, in air
    (lidar live) and underwater (sonar live)."""
    errs, sonars = [], []
    for xs, ys, sonar in episodes:
        agent.reset_episode()
        errs += [(agent.act(x, 10**9, explore=False) - y) ** 2 for x, y in zip(xs, ys, strict=True)]
        sonars.append(sonar)
    e, w = np.array(errs).reshape(-1, 3), np.concatenate(sonars) if sonars else np.zeros(0, bool)

    def mean(rows):
        return [round(float(v), 4) for v in rows.mean(0)] if len(rows) else [float("nan")] * 3

    return {"all": mean(e), "air": mean(e[~w]), "water": mean(e[w])}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--algo", default="ddpg-mlp")
    ap.add_argument("--demonstrator", default="bba-glide")
    ap.add_argument("--demos", type=int, default=200)
    ap.add_argument("--action-noise", type=float, default=0.3)
    ap.add_argument("--bc-steps", type=int, default=40000)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--episodes-per-round", type=int, default=50)
    ap.add_argument("--bc-steps-per-round", type=int, default=20000)
    ap.add_argument("--holdout", type=int, default=30, help="held-out demonstrations (episodes) for the fit error")
    ap.add_argument("--eval", type=int, default=40, help="scenarios of each suite evaluated (both tasks each)")
    ap.add_argument("--context", action="store_true",
                    help="the learner also reads its altitude and which range sensor is live (WithContext)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "clone_study")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    env = NavEnv(mode="train", reward="shaped", wind=True, randomize_scenarios=200, task_goal_fraction=0.7)
    env = WithContext(env) if args.context else env
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    agent = make_agent(args.algo, obs_dim, act_dim, seed=args.seed,
                       obs_low=env.observation_space.low, obs_high=env.observation_space.high)
    labelled = ReplayBuffer(1_000_000, obs_dim, act_dim)
    agent.use_demonstrations(labelled, 1.0, 0.0, (20, 21, 22))  # the recipe's copycat scramble
    imit = ImitationConfig(demonstrator=args.demonstrator, action_noise=args.action_noise)
    expert = make_demonstrator(args.demonstrator)
    suites = {name: write_suite_scenarios(name, ROOT / "out" / "suites" / name, args.eval)
              for name in ("train", "validation")}
    t0 = time.perf_counter()
    ref = {name: suite_successes(args.demonstrator, paths) for name, paths in suites.items()}
    print(f"{args.demonstrator}: train {ref['train']}/{2 * args.eval}, validation {ref['validation']}/{2 * args.eval}",
          flush=True)
    held = holdout_episodes(env, expert, args.holdout, args.seed, args.action_noise)
    prefill_with_demonstrations(env, ReplayBuffer(1_000_000, obs_dim, act_dim), args.demos, args.seed, imit, labelled)
    loss = pretrain_actor(agent, args.bc_steps, progress=False)
    rows, bc_total = [], args.bc_steps
    head = (f"{'round':>5} {'labels':>7} {'bc steps':>8} {'bc loss':>8} {'on-policy mse (f, v, yaw)':>26} "
            f"{'stop miss':>9} {'held-out mse':>20} {'train':>6} {'valid.':>6} {'wall s':>7}")
    print(head, flush=True)
    for k in range(args.rounds + 1):
        info = {"states": 0, "on_policy_mse": None, "stop_states": 0, "stop_miss": None}
        if k > 0:
            info = dagger_round(env, agent, expert, labelled, args.episodes_per_round, args.seed,
                                (k - 1) * args.episodes_per_round)
            loss = pretrain_actor(agent, args.bc_steps_per_round, progress=False)
            bc_total += args.bc_steps_per_round
        path = args.out / f"round_{k}.npz"
        agent.export_policy(path, {"algo": args.algo, "seed": args.seed, "study_round": k})
        info["holdout_mse"] = holdout_mse(agent, held)
        score = {name: learner_successes(agent, paths, args.context) for name, paths in suites.items()}
        row = {"round": k, "labels": len(labelled), "bc_steps": bc_total, "bc_loss": round(loss, 5), **info,
               "train": score["train"], "validation": score["validation"],
               "wall_s": round(time.perf_counter() - t0, 1)}
        rows.append(row)
        mse = "-" if info["on_policy_mse"] is None else ", ".join(f"{e:.3f}" for e in info["on_policy_mse"])
        miss = "-" if info["stop_miss"] is None else f"{100 * info['stop_miss']:.1f} %"
        held_mse = ", ".join(f"{e:.3f}" for e in info["holdout_mse"]["all"])
        print(f"{k:>5} {len(labelled):>7} {bc_total:>8} {loss:>8.4f} {mse:>26} {miss:>9} {held_mse:>20} "
              f"{score['train']:>6} {score['validation']:>6} {row['wall_s']:>7}", flush=True)
    (args.out / "study.json").write_text(json.dumps(
        {"args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
         "demonstrator": ref, "trials_per_suite": 2 * args.eval, "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.out / 'study.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
