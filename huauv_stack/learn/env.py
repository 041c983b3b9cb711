"""`huauv/Nav-v0`: the paper's navigation task as a Gymnasium env (see docs/design.md and
huauv_stack/companion/observation.py for the exact observation, action and rules).

Per 0.2 s step: action -> velocity + yaw-change setpoint -> geometric controller at the control
rate -> rotor speeds -> physics at 500 Hz. Collision: any contact, closest range < 0.5 m, or
leaving the tank. Arrival: true 3-D distance < 0.5 m. Success is always judged on ground
truth, whatever localization the observation uses.

mode="eval": start and target from the scenario's task; the episode ends at arrival.
mode="train": the start is one of the task starts (jittered), the goal is drawn in the
scenario's goal box (or, with chance task_goal_fraction, is that task's own target), and after
an arrival a new goal is drawn and the episode goes on (as in the paper), until a collision or
the step limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from controllers.geometric import GeometricController
from controllers.rotation import yaw_of_quat
from huauv_stack.companion import observation as ob
from huauv_stack.companion.bba import NavContext
from huauv_stack.learn.localization import make_localizer, needs_nav_sensors
from sim.fast import ControllerHook
from sim.generator import check_beside_fraction, generate_scenario
from sim.scenario import Scenario, load_scenario
from sim.simulator import SimConfig, Simulator

REWARDS = ("binary", "shaped")


@dataclass(frozen=True)
class NavConfig:
    """Everything that defines an env instance (saved with training runs)."""

    scenario: str = "env1"  # name or path
    task: str = "air-water"
    mode: str = "eval"  # "eval" | "train"
    reward: str = "binary"  # "binary" (paper) | "shaped" (adds 10 x progress in m per step)
    localization: str = "truth"  # "truth" | "ekf"
    wind: bool = False  # per-episode OU wind in air (mean up to 1 m/s, gust std 0.3 m/s)
    sensor_noise: bool = True
    noise: str = "tank"  # noise profile of the nav sensors
    extra_scenarios: tuple[str, ...] = ()  # more scenarios (names or paths) to train in besides `scenario`
    randomize_scenarios: int = 0  # >0: train over this many procedural scenarios too (never env2)
    # of those, the chance that each start or target gets a structure 0.6-0.8 m beside it
    # (sim/generator.py generate(seed, beside_fraction); docs/scenarios.md)
    beside_fraction: float = 0.0
    goal_max_distance_m: float = 0.0  # >0: training goals within this distance (curricula, tiny tasks)
    task_goal_fraction: float = 0.0  # training: chance that an episode's first goal is its task's target
    max_steps: int = ob.MAX_STEPS
    control_hz: float = 100.0


class NavEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, **kwargs):
        self.cfg = NavConfig(**kwargs)
        c = self.cfg
        if not 0.0 <= c.task_goal_fraction <= 1.0:
            raise ValueError(f"task_goal_fraction must be in [0, 1], got {c.task_goal_fraction}")
        check_beside_fraction(c.beside_fraction)  # here too: without randomize_scenarios nothing is generated
        if c.mode not in ("eval", "train"):
            raise ValueError(f"mode must be 'eval' or 'train', got {c.mode!r}")
        if c.reward not in REWARDS:
            raise ValueError(f"reward must be one of {REWARDS}, got {c.reward!r}")
        self.observation_space = gym.spaces.Box(ob.OBS_LOW, ob.OBS_HIGH, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(ob.ACT_DIM,), dtype=np.float32)
        base = load_scenario(c.scenario)
        base.task(c.task)  # fail early on an unknown task
        if isinstance(c.extra_scenarios, str):
            raise ValueError(f"extra_scenarios must be a list of scenario names, got {c.extra_scenarios!r}")
        extra = [load_scenario(name) for name in c.extra_scenarios]
        self._scenarios: list[Scenario] = [base, *extra] + [
            generate_scenario(1000 + i, c.beside_fraction) for i in range(c.randomize_scenarios)
        ]
        self._sims: dict[int, Simulator] = {}
        self._localizer = make_localizer(c.localization, noise=c.noise)
        self._ctrl_cls = GeometricController
        self._use(0)

    # -- helpers ---------------------------------------------------------------------------
    def _use(self, idx: int) -> None:
        if idx not in self._sims:
            c = self.cfg
            self._sims[idx] = Simulator(
                self._scenarios[idx],
                SimConfig(
                    control_hz=c.control_hz,
                    nav_sensors=needs_nav_sensors(c.localization),
                    sensor_noise=c.sensor_noise,
                    noise=c.noise,
                ),
            )
        self.sim = self._sims[idx]
        self.scenario = self._scenarios[idx]
        self.controller = self._ctrl_cls(self.sim.p)

    def _random_goal(self, start: np.ndarray) -> np.ndarray:
        """A free goal in the goal box, at least 1 m from start; with goal_max_distance_m set,
        drawn in the shell between 1 m and that distance around the start (not by rejection
        over the whole box, which rarely hits a thin shell)."""
        s, rng = self.scenario, self.np_random
        lo, hi = np.asarray(s.goal_min), np.asarray(s.goal_max)
        r_max = self.cfg.goal_max_distance_m
        for _ in range(2000):
            if r_max > 0:
                d = rng.normal(size=3)
                g = start + d / np.linalg.norm(d) * rng.uniform(1.0, max(r_max, 1.0))
                if np.any(g < lo) or np.any(g > hi):
                    continue
            else:
                g = rng.uniform(lo, hi)
                if float(np.linalg.norm(g - start)) < 1.0:
                    continue
            if s.is_free(g):
                return g
        raise RuntimeError(f"{s.source}: could not draw a free training goal in the goal box")

    def _observe(self) -> np.ndarray:
        ranges, self._range_kind = self.sim.obs_ranges()
        self._ranges = ranges
        self._min_range = float(ranges.min())
        self._estimate = self._localizer.update(self.sim)
        return self._observe_target()

    def _observe_target(self) -> np.ndarray:
        """This step's observation toward the current target, from the ranges and estimate already
        taken: a new goal in train mode must not redraw the range noise of the same instant."""
        est = self._estimate
        vals = ob.target_values(est.position_m, est.yaw_rad, self.target)
        return ob.build_observation(self._ranges, self.prev_action, vals)

    # -- gym API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        options = options or {}
        c = self.cfg
        if c.mode == "train" and len(self._scenarios) > 1:
            self._use(int(rng.integers(len(self._scenarios))))
        sim = self.sim
        sim.seed(int(rng.integers(2**31)))
        if "start" in options:
            start = np.asarray(options["start"], float)
        elif c.mode == "train":
            name = ("air-water", "water-air")[int(rng.integers(2))]
            task_goal = c.task_goal_fraction > 0.0 and rng.random() < c.task_goal_fraction
            base = np.asarray(self.scenario.task(name).start)
            start = base
            for _ in range(100):
                cand = base + rng.uniform(-0.3, 0.3, 3)
                if self.scenario.is_free(cand):
                    start = cand
                    break
        else:
            start = np.asarray(self.scenario.task(c.task).start)
        yaw = float(options.get("yaw_rad", rng.uniform(-math.pi, math.pi) if c.mode == "train" else 0.0))
        if "target" in options:
            self.target = np.asarray(options["target"], float)
        elif c.mode == "train" and "start" not in options and task_goal:
            self.target = np.asarray(self.scenario.task(name).target, float)
        elif c.mode == "train":
            self.target = self._random_goal(start)
        else:
            self.target = np.asarray(self.scenario.task(c.task).target)
        sim.reset(tuple(start), yaw_rad=yaw)
        if c.wind:
            speed, heading = rng.uniform(0.0, 1.0), rng.uniform(-math.pi, math.pi)
            sim.set_wind((speed * math.cos(heading), speed * math.sin(heading), 0.0), 0.3, 2.0)
        self.controller = self._ctrl_cls(sim.p)
        self._localizer.reset(sim)
        self.prev_action = np.zeros(ob.ACT_DIM)
        self.steps = 0
        self.t_air_s = 0.0
        self.t_water_s = 0.0
        self.goals_reached = 0
        self._prev_dist = float(np.linalg.norm(self.target - start))
        obs = self._observe()
        return obs, self._info(arrived=False, collided=False)

    def step(self, action):
        a = ob.check_action(action)
        cmd = ob.scale_action(a)
        sim = self.sim
        yaw = yaw_of_quat(sim.d.qpos[3:7])
        # The yaw change is added to the controller's yaw reference, not to the measured yaw:
        # a turn not finished in the last step is carried on, not dropped.
        sp = self.controller.yaw_change_setpoint(cmd.world_velocity(yaw), cmd.yaw_change_rad, yaw)
        # A ControllerHook lets the sim's C kernel run the controller's generated C per tick.
        sim.set_controller(ControllerHook(self.controller, sp, sim.dt_ctrl_s))
        sim.contact_seen = False
        sim.step(ob.STEP_S)
        if sim.d.qpos[2] >= self.scenario.tank.water_z:
            self.t_air_s += ob.STEP_S
        else:
            self.t_water_s += ob.STEP_S
        self.steps += 1
        self.prev_action = a
        obs = self._observe()
        pos = sim.d.qpos[0:3]
        dist = float(np.linalg.norm(self.target - pos))
        # which rule ended the episode (a trial's end reason in the evaluation): a physical contact,
        # leaving the tank, or a range return inside the task's 0.5 m collision range
        cause = ("contact" if sim.contact_seen else "out-of-tank" if sim.out_of_tank()
                 else "range<0.5m" if self._min_range < ob.COLLISION_RANGE_M else "")
        collided = bool(cause)
        arrived = dist < ob.ARRIVAL_M and not collided
        reward = 0.0
        if self.cfg.reward == "shaped":
            reward += 10.0 * (self._prev_dist - dist)
        self._prev_dist = dist
        terminated = collided
        if arrived:
            reward += 100.0
            self.goals_reached += 1
            if self.cfg.mode == "train":
                self.target = self._random_goal(pos.copy())
                self._prev_dist = float(np.linalg.norm(self.target - pos))
                obs = self._observe_target()
            else:
                terminated = True
        if collided:
            reward -= 10.0
        truncated = not terminated and self.steps >= self.cfg.max_steps
        if truncated:
            reward -= 10.0
        return obs, reward, terminated, truncated, self._info(arrived, collided, cause)

    def _info(self, arrived: bool, collided: bool, collision_cause: str = "") -> dict:
        return {
            "arrived": arrived,
            "collided": collided,
            "collision_cause": collision_cause,  # "contact", "out-of-tank", "range<0.5m" or ""
            "min_range_m": getattr(self, "_min_range", float("nan")),
            "t_air_s": self.t_air_s,
            "t_water_s": self.t_water_s,
            "goals_reached": self.goals_reached,
            "position_m": self.sim.d.qpos[0:3].copy(),
            "target_m": self.target.copy(),
            "range_sensor": self._range_kind if hasattr(self, "_range_kind") else "",
            "estimate_m": self._estimate.position_m.copy() if hasattr(self, "_estimate") else None,
            # (3, 3) m^2, the localizer's: what the supervisor's uncertainty check reads
            "estimate_cov_m2": self._estimate.position_cov.copy() if hasattr(self, "_estimate") else None,
        }


def nav_context(env, info: dict) -> NavContext:
    """The context at this step of a huauv/Nav-v0 env, from its info dict (live range sensor,
    altitude above the scenario's water surface)."""
    water_z = env.unwrapped.scenario.tank.water_z
    return NavContext(info["range_sensor"], float(info["position_m"][2] - water_z))


def make_vec_env(n: int, asynchronous: bool = True, **kwargs) -> gym.vector.VectorEnv:
    """n envs stepping in parallel processes (one per core on this machine)."""
    fns = [lambda: NavEnv(**kwargs) for _ in range(n)]
    return gym.vector.AsyncVectorEnv(fns) if asynchronous else gym.vector.SyncVectorEnv(fns)


if "huauv/Nav-v0" not in gym.registry:
    gym.register(id="huauv/Nav-v0", entry_point=NavEnv)
