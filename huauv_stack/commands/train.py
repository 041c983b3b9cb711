"""`huauv train`: train TD3-LSTM, SAC-LSTM, DDPG-MLP or SAC-MLP on the navigation env.

    huauv train --algo td3-lstm --scenario env1 --episodes 1500 --out runs/td3 --seed 0
    huauv train --out runs/td3 --resume          # continue a killed run, nothing lost
    huauv train --algo sac-lstm --out runs/sac --seeds 0,1,2 [--ray]

--config FILE (TOML or JSON) overrides the algorithm's hyperparameters (top-level keys or an
[agent] table), the env's options ([env] table: reward, wind, goal_max_distance_m,
max_steps, randomize_scenarios, ...) and learning from the demonstrator ([imitation] table:
demonstrator, action_noise, bc_steps, bc_weight, q_weight, dagger; see
huauv_stack/learn/imitation.py). The run folder's config.json records all of it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from huauv_stack.errors import UserError

ALGOS = ("td3-lstm", "sac-lstm", "ddpg-mlp", "sac-mlp")  # = huauv_stack.learn.agents.ALGOS (no import at parse time)
DEFAULT_EPISODES = 1500  # the paper's
DEFAULT_CHECKPOINT_EVERY = 50


def add_parser(sub) -> None:
    p = sub.add_parser("train", help="train a navigation policy (resumable, TensorBoard + CSV logs)",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--algo", choices=ALGOS, help="algorithm (required for a new run)")
    p.add_argument("--scenario", help="scenario name or .toml path to train in (default env1)")
    p.add_argument("--task", help="the env's task (default air-water; training draws starts near both tasks' starts)")
    p.add_argument("--episodes", type=int, help=f"training episodes (default {DEFAULT_EPISODES}, the paper's)")
    p.add_argument("--out", required=True, help="run folder (config, logs, checkpoints, policy.npz)")
    p.add_argument("--seed", type=int, help="seed (default 0)")
    p.add_argument("--seeds", help="comma-separated seeds: one run per seed, in OUT/seed_N")
    p.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                   help="with --seeds: run the seeds as Ray tasks (local Ray, or a cluster ADDRESS)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--checkpoint-every", type=int,
                   help=f"episodes between checkpoints (default {DEFAULT_CHECKPOINT_EVERY})")
    p.add_argument("--config", help="TOML or JSON file of hyperparameter and env overrides")
    p.add_argument("--demos", type=int, help="demonstrator (BBA) episodes to prefill the replay buffer (default 0)")
    p.add_argument("--init", metavar="RUN", help="start from another run's learner (its folder or checkpoint.pt): "
                   "fine-tuning, e.g. in a second scenario")
    p.add_argument("--threads", type=int, help="torch threads (default 1; on --resume, the saved run's)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-tensorboard", action="store_true", help="no TensorBoard event files")
    p.set_defaults(func=run)


def _read_config_file(path: str) -> tuple[dict, dict, dict]:
    p = Path(path)
    if not p.is_file():
        raise UserError(f"--config {path}: no such file")
    try:
        if p.suffix == ".json":
            data = json.loads(p.read_text())
        else:
            import tomllib

            data = tomllib.loads(p.read_text())
    except (ValueError, UnicodeDecodeError) as err:
        raise UserError(f"--config {path}: cannot parse: {str(err).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise UserError(f"--config {path}: must hold a table of keys")
    env = data.pop("env", {})
    agent = data.pop("agent", {})
    imitation = data.pop("imitation", {})
    if not all(isinstance(t, dict) for t in (env, agent, imitation)):
        raise UserError(f"--config {path}: [env], [agent] and [imitation] must be tables")
    dup = set(agent) & set(data)
    if dup:
        raise UserError(f"--config {path}: {', '.join(sorted(dup))} given both at top level and in [agent]")
    return {**data, **agent}, env, imitation


def _imitation(values: dict, source: str) -> dict:
    """The [imitation] table, checked and completed with its defaults ({} when not given)."""
    from huauv_stack.learn.agents.common import config_from_dict, config_to_dict
    from huauv_stack.learn.imitation import ImitationConfig

    if not values:
        return {}
    try:
        return config_to_dict(config_from_dict(ImitationConfig, values, f"{source} [imitation]"))
    except ValueError as err:
        raise UserError(str(err)) from None


def _check_env_kwargs(kwargs: dict, source: str) -> None:
    from dataclasses import fields

    from huauv_stack.learn.env import NavConfig

    known = {f.name for f in fields(NavConfig)}
    bad = sorted(set(kwargs) - known)
    if bad:
        raise UserError(f"{source}: unknown env option {bad[0]!r} (known: {', '.join(sorted(known))})")


def _positive(name: str, v: int | None) -> None:
    if v is not None and v < 1:
        raise UserError(f"{name} must be >= 1, got {v}")


def build_spec(args):
    """The RunSpec for args: from the flags for a new run, from OUT/config.json on --resume
    (flags given with --resume must agree with the saved run)."""
    from huauv_stack.learn.agents.common import config_from_dict, config_to_dict
    from huauv_stack.learn.trainer import CONFIG, RunSpec, read_spec

    _positive("--episodes", args.episodes)
    _positive("--checkpoint-every", args.checkpoint_every)
    _positive("--threads", args.threads)
    out = Path(args.out)
    agent_over, env_over, imit_over = _read_config_file(args.config) if args.config else ({}, {}, {})

    if args.resume and (out / CONFIG).exists():
        saved = read_spec(out)
        given = {"algo": args.algo, "seed": args.seed, "episodes": args.episodes, "demos": args.demos,
                 "init": args.init}
        for k, v in given.items():
            if v is not None and v != saved.get(k, "" if k == "init" else 0):
                raise UserError(f"--resume: --{k} {v} differs from the saved run's {saved.get(k, 0)} in {out / CONFIG}")
        env_kwargs = saved["env_kwargs"]
        for k, v in (("scenario", args.scenario), ("task", args.task)):
            if v is not None and v != env_kwargs.get(k):
                raise UserError(f"--resume: --{k} {v} differs from the saved run's {env_kwargs.get(k)} "
                                f"in {out / CONFIG}")
        if args.config:
            from huauv_stack.learn.agents import algo_module

            try:
                cfg = config_to_dict(config_from_dict(algo_module(saved["algo"]).Config, agent_over, args.config))
            except ValueError as err:
                raise UserError(str(err)) from None
            imit = json.loads(json.dumps(_imitation(imit_over, args.config)))
            if (json.loads(json.dumps(cfg)) != saved["config"] or {**env_kwargs, **env_over} != env_kwargs
                    or imit != saved.get("imitation", {})):
                raise UserError(f"--resume: --config {args.config} differs from the saved run's config "
                                f"in {out / CONFIG}")
        every = args.checkpoint_every or saved.get("checkpoint_every", DEFAULT_CHECKPOINT_EVERY)
        return RunSpec(algo=saved["algo"], seed=saved["seed"], episodes=saved["episodes"], env_id=saved["env_id"],
                       env_kwargs=env_kwargs, config=saved["config"], checkpoint_every=every,
                       demos=saved.get("demos", 0), imitation=saved.get("imitation", {}), init=saved.get("init", ""))

    if args.algo is None:
        raise UserError("--algo is required for a new run (or pass --resume with the --out of an existing one)")
    from huauv_stack.learn.agents import algo_module
    from sim.scenario import load_scenario

    scenario = args.scenario or "env1"
    task = args.task or "air-water"
    load_scenario(scenario).task(task)  # a bad scenario or task: one-line ScenarioError
    try:
        cfg = config_from_dict(algo_module(args.algo).Config, agent_over, args.config or "config")
    except ValueError as err:
        raise UserError(str(err)) from None
    env_kwargs = {"scenario": scenario, "task": task, "mode": "train", **env_over}
    _check_env_kwargs(env_kwargs, args.config or "env")
    if env_kwargs.get("mode") != "train":
        raise UserError(f"{args.config}: env mode must be 'train' for training")
    if args.demos is not None and args.demos < 0:
        raise UserError(f"--demos must be >= 0, got {args.demos}")
    imitation = _imitation(imit_over, args.config or "config")
    if imitation.get("bc_steps", 0) and not args.demos:
        raise UserError(f"{args.config} [imitation]: bc_steps = {imitation['bc_steps']} needs --demos N (N >= 1)")
    return RunSpec(algo=args.algo, seed=0 if args.seed is None else args.seed,
                   episodes=args.episodes or DEFAULT_EPISODES, env_kwargs=env_kwargs,
                   config=config_to_dict(cfg), checkpoint_every=args.checkpoint_every or DEFAULT_CHECKPOINT_EVERY,
                   demos=args.demos or 0, imitation=imitation, init=args.init or "")


def _saved_args(argv: list[str]) -> argparse.Namespace:
    """A saved run's command line (config.json's argv: program, "train", flags) read by this
    command's own parser, so every spelling argparse accepts (`--threads=2`, abbreviations) counts."""
    parser = argparse.ArgumentParser(add_help=False)
    add_parser(parser.add_subparsers(dest="command"))
    if argv[1:2] != ["train"]:  # a run made from the Python API saves no command line
        return argparse.Namespace(threads=None, no_tensorboard=False)
    return parser.parse_known_args(argv[1:])[0]


def io_flags(args, out: str) -> tuple[bool, int]:
    """(tensorboard, torch threads) for the run in `out`. A resumed run keeps the saved run's: events
    from its checkpoint on only would read as a whole run's, and torch's CPU sums follow the thread
    count, so other threads would not continue the run that was started."""
    from huauv_stack.learn.trainer import CONFIG, read_spec

    if not (args.resume and (Path(out) / CONFIG).exists()):
        return not args.no_tensorboard, args.threads or 1
    saved = _saved_args([str(a) for a in read_spec(out).get("argv") or []])
    saved_threads = saved.threads or 1
    if args.threads is not None and args.threads != saved_threads:
        raise UserError(f"--resume: --threads {args.threads} differs from the saved run's {saved_threads} in "
                        f"{Path(out) / CONFIG} (torch's sums follow the thread count)")
    return not (args.no_tensorboard or saved.no_tensorboard), saved_threads


def _train_one(spec, out: str, resume: bool, progress: bool, tensorboard: bool, threads: int, argv) -> dict:
    import torch

    from huauv_stack.learn.trainer import RunError, train

    torch.set_num_threads(threads)
    try:
        return train(spec, out, resume=resume, progress=progress, tensorboard=tensorboard, argv=argv)
    except RunError as err:
        raise UserError(str(err)) from None


def _summary(r: dict, algo: str, seed: int) -> str:
    return (f"{algo} seed {seed}: {r['episodes']} episodes, {r['global_step']} steps, "
            f"success {r['success_rate']:.0%} over the last 100, mean reward {r['reward_mean']:.1f}, "
            f"{r['wall_s']:.0f} s; policy {Path(r['out']) / 'policy.npz'}")


def run(args) -> int:
    if args.seeds:
        return _run_seeds(args)
    if args.ray:
        raise UserError("--ray needs --seeds (e.g. --seeds 0,1,2)")
    spec = build_spec(args)
    tensorboard, threads = io_flags(args, args.out)
    r = _train_one(spec, args.out, args.resume, not args.no_progress, tensorboard, threads, sys.argv)
    print(_summary(r, spec.algo, spec.seed))
    return 0


def _run_seeds(args) -> int:
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    except ValueError:
        raise UserError(f"--seeds {args.seeds!r}: expected comma-separated integers, e.g. 0,1,2") from None
    if not seeds or len(set(seeds)) != len(seeds):
        raise UserError(f"--seeds {args.seeds!r}: expected distinct comma-separated integers")
    if args.seed is not None:
        raise UserError("give --seed or --seeds, not both")
    jobs = []
    for s in seeds:
        a = type(args)(**{**vars(args), "seed": s, "seeds": None, "out": str(Path(args.out) / f"seed_{s}")})
        jobs.append((build_spec(a), a.out, io_flags(a, a.out)))
    if args.ray:
        results = _run_ray(args, jobs)
    else:
        results = [_train_one(spec, o, args.resume, not args.no_progress, tb, threads, sys.argv)
                   for spec, o, (tb, threads) in jobs]
    for (spec, _, _), r in zip(jobs, results, strict=True):
        print(_summary(r, spec.algo, spec.seed))
    return 0


def _run_ray(args, jobs) -> list[dict]:
    """One Ray task per seed (one CPU each), local Ray or the cluster at ADDRESS."""
    try:
        import ray
    except ImportError:
        raise UserError("--ray needs the `ray` package (pip install 'huauv-stack[ray]')") from None
    if not ray.is_initialized():
        ray.init(address=None if args.ray == "local" else args.ray, include_dashboard=False, log_to_driver=False)
    remote = ray.remote(num_cpus=1)(_train_one)
    refs = [remote.remote(spec, o, args.resume, False, tb, threads, sys.argv) for spec, o, (tb, threads) in jobs]
    return ray.get(refs)
