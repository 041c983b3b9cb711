"""The paper's evaluation protocol: N trials per (scenario, task, policy), success judged on
ground truth, per-trial randomness from seeded wind and sensor noise.

A row's JSON has the fields of docs/design.md: scenario, task, policy, trials, successes,
collisions, timeouts, t_air_mean, t_air_std, t_water_mean, t_water_std, localization, seed
(times are sim seconds over successful trials), and what made it (issue 15): commit and
commit_modified (the code), policy_sha256 (the policy file; null for the BBAs, which are code)
and scenario_sha256 (the scenario file). `row_key` is what a cached row must match to be reused
(`huauv eval --table` recomputes a row whose key differs and says which fields differ).
"""

from __future__ import annotations

import hashlib
import math
import multiprocessing as mp
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from huauv_stack.companion import observation as obs_mod
from huauv_stack.companion.loader import (  # noqa: F401  (BBA_SPECS, BUNDLED_DIR: for the table)
    BBA_SPECS,
    BUNDLED_DIR,
    PolicySpecError,
    load_nav_policy,
)
from huauv_stack.companion.policy import POLICY_FILE
from huauv_stack.companion.supervisor import SupervisorParams
from huauv_stack.errors import UserError

TRIAL_SEED_STRIDE = 100_003  # trial i of a row with seed s runs reset(seed = s * stride + i)


@dataclass
class TrialResult:
    success: bool
    collision: bool
    timeout: bool
    t_air_s: float
    t_water_s: float
    steps: int
    trajectory_m: np.ndarray = field(repr=False)
    end: str = ""  # why the trial ended (end_reason): "arrived", "time-out" or the collision's kind
    policy_steps: int | None = None  # supervised: the steps the learned policy flew (the BBA the rest)
    handovers: int | None = None  # supervised: switches policy -> bba
    closest_range_m: float = float("nan")  # the closest of the observed ranges over the trial, reset's included


def end_reason(info: dict, truncated: bool, last_cmd: obs_mod.VelocityCommand, nearest_before_m: float) -> str:
    """A trial's end in words, the key a row counts its misses by: what ended it (a contact, a
    range return inside 0.5 m, leaving the tank, the step limit), the live range sensor (LIDAR in
    air, sonar under water) and the last command's manoeuvre. A contact with more than 1 m free on
    every beam the step before met a structure the range sensor did not see ("outside the ring's
    plane": in air a pipe or a wall top above or below the LIDAR ring; under water also anything
    beside or behind the sonar's 90 deg cone)."""
    if info["arrived"]:
        return "arrived"
    if truncated and not info["collided"]:
        return "time-out"
    cause = info.get("collision_cause") or "collision"
    if last_cmd.forward_mps < 0.02:
        manoeuvre = "turning in place" if abs(last_cmd.yaw_change_rad) > 0.05 else "hovering or vertical"
    else:
        manoeuvre = "moving forward"
    unseen = ", outside the ring's plane" if cause == "contact" and nearest_before_m > 1.0 else ""
    return f"{cause} ({info.get('range_sensor') or '?'}), {manoeuvre}{unseen}"


@dataclass(frozen=True)
class Flight:
    """One trial as the env flew it, before any row's bookkeeping."""

    info: dict  # the last step's info
    truncated: bool
    last_action: np.ndarray  # policy units
    last_obs: np.ndarray  # the observation the last action was chosen on
    trajectory_m: list  # positions (world ENU), reset's first
    closest_range_m: float  # the closest of the 20 observed ranges over every observation, reset's included

    @property
    def end(self) -> str:
        return end_reason(self.info, self.truncated, obs_mod.scale_action(self.last_action),
                          float(np.min(self.last_obs[: obs_mod.N_RANGES])))


def fly_trial(env, act: Callable[[np.ndarray, dict], np.ndarray], trial_seed: int) -> Flight:
    """reset(seed=trial_seed), then act(obs, info) -> action every step until the episode ends
    (the caller resets its policy first)."""
    obs, info = env.reset(seed=trial_seed)
    traj = [info["position_m"]]
    closest = float(np.min(obs[: obs_mod.N_RANGES]))
    while True:
        action = act(obs, info)
        last_obs = obs
        obs, _r, term, trunc, info = env.step(action)
        traj.append(info["position_m"])
        closest = min(closest, float(np.min(obs[: obs_mod.N_RANGES])))
        if term or trunc:
            return Flight(info, bool(trunc), action, last_obs, traj, closest)


@contextmanager
def trial_map(workers: int) -> Iterator[Callable]:
    """A map(fn, jobs) that yields results in order, over `workers` forked processes (1: in this
    process), the pool closed on the way out: for benchmarks that fly their own trial function."""
    if workers <= 1:
        yield map
        return
    pool = mp.get_context("fork").Pool(workers)
    try:
        yield pool.imap
    finally:
        pool.close()
        pool.join()


_WORKER_CACHE: dict = {}


def trial_env(scenario: str, task: str, localization: str, sensor_noise: bool = True):
    """The evaluation's env of a (scenario, task): eval mode, wind on, one per worker process
    (reset(seed) starts every trial afresh); sensor_noise False only for the benchmarks that
    tell the noise's part apart (benchmarks/teacher_share.py)."""
    key = (scenario, task, localization, sensor_noise)
    if key not in _WORKER_CACHE:
        from huauv_stack.learn.env import NavEnv

        _WORKER_CACHE[key] = NavEnv(
            scenario=scenario, task=task, mode="eval", localization=localization, wind=True, sensor_noise=sensor_noise
        )
    return _WORKER_CACHE[key]


def worker_policy(policy_spec: str):
    """The navigator of a policy spec, loaded once per worker process."""
    key = ("policy", policy_spec)
    if key not in _WORKER_CACHE:
        _WORKER_CACHE[key] = load_nav_policy(policy_spec)
    return _WORKER_CACHE[key]


def keep_envs_of(scenario: str) -> None:
    """Drop this process's envs of every other scenario (a suite has a hundred of them); the
    cached policies stay."""
    for k in [k for k in _WORKER_CACHE if k[0] != "policy" and k[0] != scenario]:
        del _WORKER_CACHE[k]


def _supervised(policy_spec: str, supervisor: tuple[str, ...]):
    """The learned policy under the supervisor (docs/supervisor.md) with SupervisorParams
    overrides NAME=VALUE, as `huauv fly` runs it on the vehicle; one per worker process."""
    from huauv_stack.companion.supervisor import SupervisedPolicy, SupervisorParams

    key = ("supervised", policy_spec, supervisor)
    if key not in _WORKER_CACHE:
        _WORKER_CACHE[key] = SupervisedPolicy(load_nav_policy(policy_spec).policy,
                                              SupervisorParams().with_overrides(list(supervisor)))
    return _WORKER_CACHE[key]


def run_trial(policy_spec: str, scenario: str, task: str, trial_seed: int, localization: str = "truth",
              supervisor: tuple[str, ...] | None = None) -> TrialResult:
    """One trial; supervisor (a tuple of SupervisorParams overrides, () for the defaults): the
    learned policy flies under the supervisor, the BBA taking over on a fault."""
    from huauv_stack.learn.env import nav_context

    env = trial_env(scenario, task, localization)
    if supervisor is None:
        policy = worker_policy(policy_spec)

        def fly(obs, info):
            return policy.act(obs, nav_context(env, info))
    else:
        policy = _supervised(policy_spec, supervisor)

        def fly(obs, info):  # the estimate's covariance, as the navigator has it from its EKF
            return policy.act(obs, nav_context(env, info), position_cov=info["estimate_cov_m2"])
    policy.reset()
    flight = fly_trial(env, fly, trial_seed)
    info, trunc, end, flown = flight.info, flight.truncated, flight.end, {}
    if supervisor is not None:
        flown = {"policy_steps": int(policy.sup.steps_in_mode.get("policy", 0)),
                 "handovers": sum(s.to_mode == "bba" for s in policy.switches)}
        if not info["arrived"]:
            end += f", {policy.mode} flying"
    return TrialResult(
        success=bool(info["arrived"]),
        collision=bool(info["collided"]),
        timeout=bool(trunc and not info["arrived"]),
        t_air_s=float(info["t_air_s"]),
        t_water_s=float(info["t_water_s"]),
        steps=env.steps,
        trajectory_m=np.array(flight.trajectory_m),
        end=end,
        **flown,
        closest_range_m=flight.closest_range_m,
    )


def _trial_job(args):
    return run_trial(*args)


def run_row(
    policy: str,
    scenario: str,
    task: str,
    trials: int = 100,
    seed: int = 0,
    localization: str = "truth",
    workers: int = 1,
    progress: bool = True,
    ray_address: str | None = None,
    supervisor: tuple[str, ...] | None = None,
) -> tuple[dict, list[TrialResult]]:
    """`trials` trials of one policy, scenario and task; supervisor: see run_trial (the row then
    has "supervisor" and the learned policy's share of the steps)."""
    if trials < 1:
        raise UserError(f"--trials must be >= 1, got {trials}")
    if workers < 1:
        raise UserError(f"--workers must be >= 1, got {workers}")
    key = row_key(policy, scenario, task, trials, seed, localization, supervisor)  # bad input: before any trial
    jobs = [(policy, scenario, task, seed * TRIAL_SEED_STRIDE + i, localization, supervisor) for i in range(trials)]
    from tqdm import tqdm

    bar = tqdm(total=trials, desc=f"{scenario} {task} {policy}", disable=not progress, leave=False)
    results: list[TrialResult] = []
    if ray_address is not None:
        for r in _ray_map(jobs, ray_address):
            results.append(r)
            bar.update()
            bar.set_postfix(success=sum(r.success for r in results))
    elif workers == 1:
        for j in jobs:
            results.append(_trial_job(j))
            bar.update()
            bar.set_postfix(success=sum(r.success for r in results))
    else:
        with mp.get_context("fork").Pool(workers) as pool:
            for r in pool.imap(_trial_job, jobs):
                results.append(r)
                bar.update()
                bar.set_postfix(success=sum(r.success for r in results))
    bar.close()
    return {**summarize(results, policy, scenario, task, localization, seed), **key, **who_flew_row(results)}, results


def who_flew_row(results: list[TrialResult]) -> dict:
    """A supervised row's share of the steps the learned policy flew (per trial: mean and the
    lowest), the trials where it flew >= 90 % of the steps and arrived, and the hand-overs."""
    if not results or results[0].policy_steps is None:
        return {}
    shares = [r.policy_steps / max(r.steps, 1) for r in results]
    return {"policy_share_mean": round(float(np.mean(shares)), 4), "policy_share_min": round(min(shares), 4),
            "arrived_policy_90": sum(r.success and s >= 0.9 for r, s in zip(results, shares, strict=True)),
            "handovers_mean": round(float(np.mean([r.handovers for r in results])), 3)}


# --- what made a row -----------------------------------------------------------------------

KEY_FIELDS = ("scenario", "task", "policy", "trials", "seed", "localization", "commit", "policy_sha256",
              "scenario_sha256", "supervisor")


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def code_commit() -> dict:
    """{"commit": SHA or None, "commit_modified": bool or None} of this checkout, asked of git at
    each call (a long-lived process may outlive a commit)."""
    from huauv_stack.learn.agents.common import git_commit

    g = git_commit()
    return {"commit": g["git_commit"], "commit_modified": g["git_dirty"]}


def policy_file(spec: str) -> Path | None:
    """The file whose bytes are the policy (None for the BBAs); PolicySpecError (a UserError,
    one line) when the spec names no loadable policy. Loads it once, so a bad file fails here."""
    try:
        nav = load_nav_policy(spec)
    except PolicySpecError as err:
        raise UserError(f"--policy {err}") from None
    if nav.path is None:
        return None
    return nav.path / POLICY_FILE if nav.path.is_dir() else nav.path


def row_key(policy: str, scenario: str, task: str, trials: int, seed: int, localization: str,
            supervisor: tuple[str, ...] | None = None) -> dict:
    """What a row is the result of: the request, the code's commit and the policy's and the
    scenario's bytes (and, supervised, the supervisor's parameters). Checks the policy, the
    scenario and the supervisor's overrides (one-line UserError) on the way."""
    from sim.scenario import load_scenario

    sc = load_scenario(scenario)
    sc.task(task)
    src = Path(sc.source)
    pf = policy_file(policy)
    key = {"scenario": scenario, "task": task, "policy": policy, "trials": int(trials), "seed": int(seed),
           "localization": localization, **code_commit(),
           "policy_sha256": sha256_file(pf) if pf is not None else None,
           "scenario_sha256": sha256_file(src) if src.is_file() else None}
    if supervisor is not None:
        from dataclasses import asdict

        if pf is None:
            raise UserError(f"--supervised: {policy} is a BBA; the supervisor supervises a learned policy")
        key["supervisor"] = asdict(SupervisorParams.from_cli(supervisor))
    return key


def key_mismatch(row: dict, key: dict, any_commit: bool = False) -> list[str]:
    """The key fields where a cached row differs from `key` ('field: cached -> wanted'), []
    when it can be reused. any_commit: a row from another commit is reused (the rest must match)."""
    out = []
    for k in KEY_FIELDS:
        if k == "commit" and any_commit:
            continue
        missing = None if k == "supervisor" else "<missing>"  # a row without one flew unsupervised
        have, want = row.get(k, missing), key.get(k)
        if have != want:
            out.append(f"{k}: {_short(have)} -> {_short(want)}")
    return out


def _short(v):
    """A hash shown by its first 12 hex digits."""
    return v[:12] if isinstance(v, str) and len(v) >= 40 and all(c in "0123456789abcdef" for c in v) else v


def _ray_map(jobs: list[tuple], address: str):
    """Trials as Ray tasks: "local" starts a local Ray on this machine's cores; any other value
    is a cluster address (ray://host:10001 or host:6379). Results come back in trial order."""
    try:
        import ray
    except ImportError:
        raise UserError("--ray needs the `ray` package (pip install 'huauv-stack[ray]')") from None
    if not ray.is_initialized():
        ray.init(address=None if address == "local" else address, include_dashboard=False,
                 log_to_driver=False, configure_logging=False)
    remote = ray.remote(_trial_job)
    refs = [remote.remote(j) for j in jobs]
    for ref in refs:
        yield ray.get(ref)


def _mean_std(xs: list[float]) -> tuple[float | None, float | None]:
    if not xs:
        return None, None
    return round(float(np.mean(xs)), 3), round(float(np.std(xs)), 3)


def summarize(results: list[TrialResult], policy: str, scenario: str, task: str, localization: str, seed: int) -> dict:
    ok = [r for r in results if r.success]
    ta_m, ta_s = _mean_std([r.t_air_s for r in ok])
    tw_m, tw_s = _mean_std([r.t_water_s for r in ok])
    return {
        "scenario": scenario,
        "task": task,
        "policy": policy,
        "trials": len(results),
        "successes": len(ok),
        "collisions": sum(r.collision for r in results),
        "timeouts": sum(r.timeout for r in results),
        "t_air_mean": ta_m,
        "t_air_std": ta_s,
        "t_water_mean": tw_m,
        "t_water_std": tw_s,
        "localization": localization,
        "seed": seed,
        "misses": dict(Counter(r.end for r in results if not r.success and r.end).most_common()),
        **clearance(results),
    }


NEAR_PASS_M = SupervisorParams().collision_floor_m  # an arrival that came closer flew past the supervisor's floor


def clearance(results: list[TrialResult]) -> dict:
    """The margin the trials kept: the median over trials of each one's closest observed range
    (m), and the arrivals that came closer than NEAR_PASS_M on the way (docs/design.md, "Evaluation row JSON")."""
    closest = [r.closest_range_m for r in results if not np.isnan(r.closest_range_m)]
    return {"closest_range_median_m": round(float(np.median(closest)), 3) if closest else None,
            "near_pass_arrivals": sum(r.success and r.closest_range_m < NEAR_PASS_M for r in results)}


def count_misses(rows: list[dict]) -> dict[str, int]:
    """The end reasons of the missed trials over rows (a row cached before the count has none)."""
    total: Counter = Counter()
    for row in rows:
        total.update(row.get("misses") or {})
    return dict(total.most_common())


def format_misses(misses: dict[str, int]) -> str:
    return "; ".join(f"{n} {why}" for why, n in misses.items()) or "none"


# --- the paper's Table I ---------------------------------------------------------------------

PAPER_TABLE_I = {
    # (env, task, policy): (t_air, t_water, successes) from the paper's Table I. Det. = td3-lstm,
    # Sto. = sac-lstm, Det./Sto. Grando et al. = ddpg-mlp / sac-mlp.
    ("env1", "air-water", "td3-lstm"): ("76.28 +- 63.20", "12.51 +- 20.71", 94),
    ("env1", "air-water", "sac-lstm"): ("21.79 +- 4.57", "25.58 +- 5.70", 100),
    ("env1", "air-water", "sac-mlp"): ("42.46 +- 62.94", "13.13 +- 15.15", 42),
    ("env1", "air-water", "ddpg-mlp"): ("13.84 +- 2.11", "5.44 +- 1.73", 100),
    ("env1", "air-water", "bba"): ("32.42 +- 1.79", "21.27 +- 0.18", 100),
    ("env1", "water-air", "td3-lstm"): ("24.66 +- 10.06", "5.0 +- 0.71", 83),
    ("env1", "water-air", "sac-lstm"): ("79.73 +- 27.91", "5.41 +- 0.34", 100),
    ("env2", "air-water", "td3-lstm"): ("61.94 +- 45.29", "8.44 +- 9.09", 73),
    ("env2", "air-water", "sac-lstm"): ("14.89 +- 1.12", "18.48 +- 6.24", 94),
    ("env2", "air-water", "sac-mlp"): ("-", "-", 0),
    ("env2", "air-water", "ddpg-mlp"): ("-", "-", 0),
    ("env2", "air-water", "bba"): ("39.69 +- 21.92", "11.32 +- 7.46", 28),
    ("env2", "water-air", "td3-lstm"): ("8.54 +- 4.44", "4.27 +- 0.47", 8),
    ("env2", "water-air", "sac-lstm"): ("15.43 +- 13.39", "6.60 +- 1.75", 10),
    ("env2", "water-air", "sac-mlp"): ("-", "-", 0),
    ("env2", "water-air", "ddpg-mlp"): ("-", "-", 0),
    ("env2", "water-air", "bba"): ("34.3 +- 22.93", "6.13 +- 17.22", 8),
}
TABLE_POLICIES = ("td3-lstm", "sac-lstm", "ddpg-mlp", "sac-mlp", "bba", "bba-glide", "bba-glide-late",
                  "bba-glide-wide", "bba-glide-squeeze")


def paper_row(scenario: str, task: str, policy: str):
    """The paper's Table I entry for a row of ours, or None. `policy` may be "bundled:NAME"; a
    `-paper` policy (pure RL as the paper trains, docs/results_paper.md) is compared with the
    paper's row of the same algorithm."""
    name = policy.split(":")[-1].removesuffix("-paper")
    return PAPER_TABLE_I.get((scenario, task, name))


def fmt_time(mean, std) -> str:
    if mean is None:
        return "-"
    return f"{mean:.2f} +- {std:.2f}"


def format_table(rows: list[dict]) -> str:
    """Table I: our successes out of the row's trials beside the paper's (out of 100)."""
    head = f"{'Env':<5} {'Test':<22} {'t_air (s)':>16} {'t_water (s)':>16} {'Success':>9}   paper (/100)"
    lines = [head, "-" * len(head)]
    for r in rows:
        label = r["policy"].split(":")[-1]
        short = {"air-water": "A-W", "water-air": "W-A"}[r["task"]]
        paper = paper_row(r["scenario"], r["task"], label)
        ptxt = f"{paper[2]}" if paper else ""
        succ = f"{r['successes']}/{r['trials']}"
        lines.append(
            f"{r['scenario'][-1]:<5} {short + ' ' + label:<22} {fmt_time(r['t_air_mean'], r['t_air_std']):>16} "
            f"{fmt_time(r['t_water_mean'], r['t_water_std']):>16} {succ:>9}   {ptxt}"
        )
    return "\n".join(lines)


def _scene_axes(scenario_name: str, task: str):
    """A figure with top and side views of the scenario (obstacles, water, start, target)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sim.scenario import Box, Cylinder, Pipe, load_scenario

    scn = load_scenario(scenario_name)
    t = scn.task(task)
    fig, (top, side) = plt.subplots(1, 2, figsize=(12, 5))
    for ob in scn.obstacles:
        if isinstance(ob, Cylinder):
            top.add_patch(plt.Circle(ob.center, ob.radius, color="0.6"))
            side.add_patch(
                plt.Rectangle((ob.center[0] - ob.radius, ob.z[0]), 2 * ob.radius, ob.z[1] - ob.z[0], color="0.8")
            )
        elif isinstance(ob, Box):
            c, s = math.cos(math.radians(ob.yaw_deg)), math.sin(math.radians(ob.yaw_deg))
            hx, hy = ob.size[0] / 2, ob.size[1] / 2
            corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ np.array([[c, s], [-s, c]])
            top.add_patch(plt.Polygon(corners + ob.center[:2], color="0.6"))
            ext = abs(hx * c) + abs(hy * s)
            bottom = ob.center[2] - ob.size[2] / 2
            side.add_patch(plt.Rectangle((ob.center[0] - ext, bottom), 2 * ext, ob.size[2], color="0.8"))
        elif isinstance(ob, Pipe):
            top.plot([ob.start[0], ob.end[0]], [ob.start[1], ob.end[1]], color="0.6", lw=max(1.0, ob.radius * 40))
            side.plot([ob.start[0], ob.end[0]], [ob.start[2], ob.end[2]], color="0.7", lw=max(1.0, ob.radius * 40))
    hx, hy = scn.tank.half_xy
    for ax, (i, j) in ((top, (0, 1)), (side, (0, 2))):
        ax.plot(t.start[i], t.start[j], "k^", ms=9, label="start")
        ax.plot(t.target[i], t.target[j], "r*", ms=13, label="target")
        ax.set_xlim(-hx, hx)
        ax.set_xlabel("x (m)")
    top.set_ylim(-hy, hy)
    top.set_ylabel("y (m)")
    top.set_aspect("equal")
    top.set_title("top view")
    side.axhline(scn.tank.water_z, color="tab:blue", lw=1.5, label="water surface")
    side.axhspan(scn.tank.floor_z, scn.tank.water_z, color="tab:blue", alpha=0.08)
    side.set_ylim(scn.tank.floor_z, scn.tank.top_z)
    side.set_ylabel("z (m)")
    side.set_title("side view (x-z)")
    return plt, fig, top, side


def plot_trajectories(results: list[TrialResult], scenario_name: str, task: str, path: Path, title: str) -> None:
    plt, fig, top, side = _scene_axes(scenario_name, task)
    for r in results:
        col = "tab:green" if r.success else ("tab:red" if r.collision else "tab:orange")
        top.plot(r.trajectory_m[:, 0], r.trajectory_m[:, 1], color=col, lw=0.8, alpha=0.6)
        side.plot(r.trajectory_m[:, 0], r.trajectory_m[:, 2], color=col, lw=0.8, alpha=0.6)
    side.legend(loc="upper right", fontsize=8)
    fig.suptitle(title + "   (green: success, red: collision, orange: timeout)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def who_flew(supervisor: dict, rows: int, learned: bool) -> dict:
    """Who flew each step of a mission, from the navigator's summary JSON ("supervisor": its
    switches, each with the step it took effect) and the trace's row count (row k = step k; the
    last row is the final state, no action). Returns the mode per row ("modes"), the steps per
    mode, the hand-overs and the reasons the BBA took over, counted by check
    (docs/supervisor.md)."""
    if not supervisor.get("enabled"):
        mode0 = "policy" if learned else "bba"
        modes = [mode0] * rows
        switches = []
    else:
        switches = sorted(supervisor.get("switches", []), key=lambda sw: sw["step"])
        modes = ["policy" if learned else "bba"] * rows
        for sw in switches:
            for k in range(max(int(sw["step"]), 0), rows):
                modes[k] = sw["to"]
    flown = modes[:-1] if rows else []
    steps = {m: flown.count(m) for m in ("policy", "bba", "hold", "surface")}
    if supervisor.get("enabled") and supervisor.get("steps_in_mode"):
        steps = {m: int(supervisor["steps_in_mode"].get(m, 0)) for m in ("policy", "bba", "hold", "surface")}
    reasons: dict[str, int] = {}
    for sw in switches:
        if sw["to"] == "bba" and sw["from"] == "policy":
            for why in sw["reasons"]:
                kind = why.split(":", 1)[0]
                reasons[kind] = reasons.get(kind, 0) + 1
    return {"steps": steps, "handovers": switches, "to_bba_reasons": reasons,
            "fault_steps": dict(supervisor.get("fault_steps", {})),
            "policy_latched": bool(supervisor.get("policy_latched", False)), "modes": modes}


MODE_COLOURS = {"policy": "tab:green", "bba": "tab:orange", "hold": "tab:red", "surface": "tab:purple"}


def plot_mission(trajectory_m: np.ndarray, modes: list[str], scenario_name: str, task: str, path: Path,
                 title: str) -> None:
    """One flight, each step's segment coloured by who flew it (the supervisor's mode: the learned
    policy, the BBA fallback, the lost-link hold or surface); a hand-over (a change of mode) is
    marked with an x. trajectory_m: (N, 3) world positions, one per step; modes: N names."""
    if len(modes) != len(trajectory_m):
        raise ValueError(f"plot_mission: {len(modes)} modes for {len(trajectory_m)} positions")
    plt, fig, top, side = _scene_axes(scenario_name, task)
    xyz = np.asarray(trajectory_m, float)
    counts: dict[str, int] = {}
    for m in modes[:-1]:  # segment k (row k to k + 1) is step k, flown in its mode
        counts[m] = counts.get(m, 0) + 1
    for ax, (i, j) in ((top, (0, 1)), (side, (0, 2))):
        for k in range(len(xyz) - 1):
            ax.plot(xyz[k:k + 2, i], xyz[k:k + 2, j], color=MODE_COLOURS.get(modes[k], "k"), lw=2.0)
        hand = [k for k in range(1, len(modes)) if modes[k] != modes[k - 1]]
        if hand:
            ax.plot(xyz[hand, i], xyz[hand, j], "kx", ms=8, mew=2, label=f"hand-over ({len(hand)})")
    for m, c in MODE_COLOURS.items():
        if m in counts:
            side.plot([], [], color=c, lw=3, label=f"{m}: {counts[m]} steps")
    side.legend(loc="upper right", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_success_bars(rows: list[dict], path: Path, title: str = "") -> None:
    """Our success rate per row beside the paper's (Table I, where it reports the row)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [f"{r['scenario']} {r['task']}\n{r['policy'].split(':')[-1]}" for r in rows]
    ours = [100.0 * r["successes"] / r["trials"] for r in rows]
    paper = [paper_row(r["scenario"], r["task"], r["policy"]) for r in rows]
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(max(6, 0.9 * len(rows)), 4.5))
    ax.bar(x - 0.2, ours, width=0.4, color="tab:green", label="ours")
    px = [i for i, v in enumerate(paper) if v is not None]
    ax.bar(x[px] + 0.2, [paper[i][2] for i in px], width=0.4, color="0.6", label="paper (Table I)")
    for i, r in enumerate(rows):
        ax.text(i - 0.2, ours[i] + 1, f"{r['successes']}/{r['trials']}", ha="center", fontsize=6, rotation=90)
    ax.set_xticks(x, labels, rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 115)
    ax.legend(fontsize=8, loc="upper right")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --- suites of generated scenarios (issue 16; docs/scenarios.md) ----------------------------


def write_suite_scenarios(suite_name: str, folder: Path, count: int | None = None) -> list[Path]:
    """The suite's scenarios as TOML files in `folder` (procSEED.toml), so that the env loads
    them by path as any scenario file and a row's scenario_sha256 is the file's. A file is
    rewritten only when its text differs (the generator is deterministic per seed)."""
    from sim.generator import suite as get_suite
    from sim.generator import suite_scenarios
    from sim.scenario import write_scenario_file

    try:
        get_suite(suite_name)
    except ValueError as err:
        raise UserError(f"--suite {err}") from None
    return [write_scenario_file(scn, folder) for scn in suite_scenarios(suite_name, count)]


def _suite_trial_job(args):
    """run_trial, keeping in this process the envs of one scenario file at a time (a suite has
    a hundred of them)."""
    keep_envs_of(args[1])
    return run_trial(*args)


def run_suite(
    policy: str,
    suite_name: str,
    scenario_files: list[Path],
    tasks: tuple[str, ...] = ("air-water", "water-air"),
    trials_per_scenario: int = 1,
    seed: int = 0,
    localization: str = "truth",
    workers: int = 1,
    progress: bool = True,
) -> dict:
    """Every (scenario file, task) of a suite as a row (trial i of every row runs
    reset(seed = seed * TRIAL_SEED_STRIDE + i), as run_row's), and the totals. Returns
    {"suite", "policy", "tasks", "scenarios", "trials_per_scenario", "trials", "successes",
    "collisions", "timeouts", "success_pct", "t_mission_mean" (s, over successful trials),
    "by_task": {task: {"trials", "successes"}}, the key fields of a row but the scenario's, and
    "rows": one row per (scenario, task) with "scenario_name" and "suite_seed" added}."""
    if trials_per_scenario < 1:
        raise UserError(f"--trials-per-scenario must be >= 1, got {trials_per_scenario}")
    if workers < 1:
        raise UserError(f"--workers must be >= 1, got {workers}")
    if not scenario_files:
        raise UserError("--scenarios: the suite slice is empty")
    paths = [str(p) for p in scenario_files]
    base = row_key(policy, paths[0], tasks[0], trials_per_scenario, seed, localization)  # checks the policy
    cells = [(p, t) for p in paths for t in tasks]
    jobs = [(policy, p, t, seed * TRIAL_SEED_STRIDE + i, localization) for p, t in cells
            for i in range(trials_per_scenario)]
    from tqdm import tqdm

    bar = tqdm(total=len(jobs), desc=f"{suite_name} {policy}", disable=not progress, leave=False)
    results: list[TrialResult] = []
    if workers == 1:
        it = map(_suite_trial_job, jobs)
        pool = None
    else:
        pool = mp.get_context("fork").Pool(workers)
        it = pool.imap(_suite_trial_job, jobs)
    try:
        for r in it:
            results.append(r)
            bar.update()
            bar.set_postfix(success=sum(x.success for x in results))
    finally:
        if pool is not None:
            pool.close()
            pool.join()
        bar.close()
        for k in [k for k in _WORKER_CACHE if k[0] != "policy"]:
            del _WORKER_CACHE[k]
    rows = []
    k = trials_per_scenario
    for j, (p, t) in enumerate(cells):
        rs = results[j * k:(j + 1) * k]
        name = Path(p).stem
        key = {**base, "scenario": p, "task": t, "scenario_sha256": sha256_file(Path(p))}
        rows.append({**summarize(rs, policy, p, t, localization, seed), **key,
                     "scenario_name": name, "suite_seed": int(name.removeprefix("proc"))})
    ok = [r for r in results if r.success]
    by_task = {t: {"trials": sum(r["trials"] for r in rows if r["task"] == t),
                   "successes": sum(r["successes"] for r in rows if r["task"] == t)} for t in tasks}
    head = {f: base[f] for f in ("policy", "seed", "localization", "commit", "commit_modified", "policy_sha256")}
    return {
        "suite": suite_name, **head, "tasks": list(tasks), "scenarios": len(paths),
        "trials_per_scenario": trials_per_scenario,
        "trials": len(results), "successes": len(ok),
        "collisions": sum(r.collision for r in results), "timeouts": sum(r.timeout for r in results),
        "success_pct": round(100.0 * len(ok) / len(results), 2),
        "t_mission_mean": round(float(np.mean([r.t_air_s + r.t_water_s for r in ok])), 3) if ok else None,
        "by_task": by_task, "misses": count_misses(rows), **clearance(results), "rows": rows,
    }


def _policy_label(spec: str) -> str:
    return spec.split(":")[-1] if spec.startswith("bundled:") or spec in BBA_SPECS else Path(spec).name


def format_suite(results: list[dict]) -> str:
    """The per-scenario breakdown of one or more policies' suite results (the same suite slice
    and tasks), then the totals by task and in all."""
    first = results[0]
    labels = [_policy_label(r["policy"]) for r in results]
    w = max(12, *(len(x) + 2 for x in labels))
    head = f"{'scenario':<12} {'task':<10} " + "".join(f"{x:>{w}}" for x in labels)
    lines = [f"# suite {first['suite']}: {first['scenarios']} scenarios x {len(first['tasks'])} task(s) x "
             f"{first['trials_per_scenario']} trial(s); successes/trials (mean mission time of the successes, s)",
             head, "-" * len(head)]
    for i, row in enumerate(first["rows"]):
        cells = []
        for r in results:
            x = r["rows"][i]
            t = (x["t_air_mean"] or 0.0) + (x["t_water_mean"] or 0.0) if x["successes"] else None
            cells.append(f"{x['successes']}/{x['trials']}" + (f" ({t:.0f})" if t is not None else " (-)"))
        lines.append(f"{row['scenario_name']:<12} {row['task']:<10} " + "".join(f"{c:>{w}}" for c in cells))
    lines.append("-" * len(head))
    for t in first["tasks"]:
        cells = [f"{r['by_task'][t]['successes']}/{r['by_task'][t]['trials']}" for r in results]
        lines.append(f"{'total':<12} {t:<10} " + "".join(f"{c:>{w}}" for c in cells))
    cells = [f"{r['successes']}/{r['trials']}" for r in results]
    lines.append(f"{'TOTAL':<12} {'both' if len(first['tasks']) > 1 else first['tasks'][0]:<10} "
                 + "".join(f"{c:>{w}}" for c in cells))
    cells = [f"{r['success_pct']:.1f} %" for r in results]
    lines.append(f"{'':<12} {'':<10} " + "".join(f"{c:>{w}}" for c in cells))
    if all(r.get("closest_range_median_m") is not None for r in results):  # rows cached before it have none
        cells = [f"{r['closest_range_median_m']:.2f} m" for r in results]
        lines.append(f"{'closest':<12} {'median':<10} " + "".join(f"{c:>{w}}" for c in cells))
        cells = [str(r["near_pass_arrivals"]) for r in results]
        lines.append(f"{'arrived':<12} {f'< {NEAR_PASS_M} m':<10} " + "".join(f"{c:>{w}}" for c in cells))
    return "\n".join(lines)


def plot_suite(results: list[dict], path: Path, title: str = "") -> None:
    """Per-scenario success bars, one panel per task, one bar per policy (the first is the
    evaluated policy, the others beside it); the legend gives each policy's total."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = results[0]
    tasks = first["tasks"]
    names = [r["scenario_name"] for r in first["rows"] if r["task"] == tasks[0]]
    x = np.arange(len(names))
    width = 0.8 / len(results)
    fig, axes = plt.subplots(len(tasks), 1, figsize=(max(8, 0.22 * len(names) * len(results) + 2), 3.2 * len(tasks)),
                             squeeze=False)
    colours = ["tab:green", "tab:orange", "tab:blue", "tab:purple", "tab:red", "0.5"]
    for ax, task in zip(axes[:, 0], tasks, strict=True):
        for k, r in enumerate(results):
            rows = [row for row in r["rows"] if row["task"] == task]
            pct = [100.0 * row["successes"] / row["trials"] for row in rows]
            tot = r["by_task"][task]
            ax.bar(x - 0.4 + (k + 0.5) * width, pct, width=width, color=colours[k % len(colours)],
                   label=f"{_policy_label(r['policy'])}: {tot['successes']}/{tot['trials']}")
        ax.set_xticks(x, names, rotation=90, fontsize=6)
        ax.set_xlim(-0.6, len(names) - 0.4)
        ax.set_ylim(0, 112)
        ax.set_ylabel(f"{task}\nsuccess (%)")
        ax.legend(fontsize=7, loc="upper right", ncol=len(results))
    axes[0, 0].set_title(title or f"suite {first['suite']}")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
