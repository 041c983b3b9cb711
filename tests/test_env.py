"""The Gymnasium env: checker, seeding, determinism, the task's rules, training mode."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import huauv_stack.learn.env  # noqa: F401  (registers huauv/Nav-v0)
from huauv_stack.companion.observation import ActionError
from huauv_stack.learn.env import NavEnv, make_vec_env


@pytest.mark.parametrize("scenario", ["env1", "env2"])
def test_env_checker_passes(scenario):
    env = gym.make("huauv/Nav-v0", scenario=scenario, task="air-water")
    check_env(env.unwrapped, skip_render_check=True)


def test_spaces_and_first_observation():
    env = NavEnv(scenario="env1", task="air-water")
    obs, info = env.reset(seed=0)
    assert obs.shape == (26,) and obs.dtype == np.float32
    assert env.action_space.shape == (3,)
    # start (0, 0, 2.5), target (3.6, -2.4, -1.0): distance and elevation are analytic
    d = np.array([3.6, -2.4, -3.5])
    assert obs[23] == pytest.approx(np.linalg.norm(d), abs=1e-4)
    assert obs[25] == pytest.approx(np.arctan2(-3.5, np.hypot(3.6, 2.4)), abs=1e-4)
    assert obs[24] == pytest.approx(np.arctan2(-2.4, 3.6), abs=1e-4)  # yaw 0 at the start
    np.testing.assert_array_equal(obs[20:23], 0.0)


def test_same_seed_same_trajectory():
    def run(seed):
        env = NavEnv(scenario="env1", task="air-water", wind=True)
        env.reset(seed=seed)
        rng = np.random.default_rng(5)
        out = []
        for _ in range(15):
            obs, *_ = env.step(rng.uniform(-1, 1, 3))
            out.append(obs)
        return np.array(out)

    a, b, c = run(3), run(3), run(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_bad_actions_are_refused_with_a_reason():
    env = NavEnv(scenario="env1", task="air-water")
    env.reset(seed=0)
    with pytest.raises(ActionError, match="NaN"):
        env.step(np.array([np.nan, 0, 0]))
    with pytest.raises(ActionError, match="outside"):
        env.step(np.array([2.0, 0, 0]))
    with pytest.raises(ActionError, match="shape"):
        env.step(np.zeros(4))


def test_action_scaling_moves_the_vehicle_as_commanded():
    env = NavEnv(scenario="env1", task="air-water", sensor_noise=False)
    env.reset(seed=0, options={"start": (-3.0, 0.0, 2.5), "yaw_rad": 0.0, "target": (3.0, 0.0, 2.5)})
    for _ in range(25):  # 5 s at full forward speed, level, no turn
        obs, r, term, trunc, info = env.step(np.array([1.0, 0.0, 0.0]))
    assert not term
    vx = env.sim.d.qvel[0]
    assert vx == pytest.approx(0.25, abs=0.03)
    assert info["position_m"][0] > -3.0 + 0.9


def test_collision_ends_episode_with_penalty():
    env = NavEnv(scenario="env1", task="air-water")
    # face the column at (2, 2) from 1.3 m away and drive into it
    env.reset(seed=0, options={"start": (0.9, 0.9, 2.5), "yaw_rad": np.pi / 4})
    for _ in range(100):
        obs, r, term, trunc, info = env.step(np.array([1.0, 0.0, 0.0]))
        if term:
            break
    assert term and info["collided"] and r == -10.0
    assert np.linalg.norm(info["position_m"][:2] - 2.0) > 0.6  # stopped by the range rule before contact
    assert info["collision_cause"] == "range<0.5m" and info["min_range_m"] < 0.5


def test_arrival_reward_and_training_mode_continues():
    env = NavEnv(scenario="env1", task="air-water", mode="train")
    env.reset(seed=1, options={"start": (0.0, 0.0, 2.5), "target": (0.6, 0.0, 2.5), "yaw_rad": 0.0})
    total, arrived = 0.0, False
    for _ in range(40):
        obs, r, term, trunc, info = env.step(np.array([1.0, 0.0, 0.0]))
        total += r
        if info["arrived"]:
            arrived = True
            break
    assert arrived and r == 100.0 and not term
    assert not np.allclose(info["target_m"], (0.6, 0.0, 2.5))  # a new goal was drawn
    assert env.scenario.is_free(info["target_m"])


def test_new_training_goal_keeps_the_step_s_range_draw():
    """On an arrival in train mode the observation toward the new goal reuses the ranges read at
    that instant: one noisy range read per step, not a second draw of the noise."""
    env = NavEnv(scenario="env1", task="air-water", mode="train", sensor_noise=True)
    env.reset(seed=1, options={"start": (0.0, 0.0, 2.5), "target": (0.6, 0.0, 2.5), "yaw_rad": 0.0})
    reads: list[np.ndarray] = []
    read_ranges = env.sim.obs_ranges

    def counted():
        out = read_ranges()
        reads.append(np.asarray(out[0], float).copy())
        return out

    env.sim.obs_ranges = counted
    for _ in range(40):
        before = len(reads)
        obs, r, term, trunc, info = env.step(np.array([1.0, 0.0, 0.0]))
        if info["arrived"]:
            break
    assert info["arrived"] and len(reads) - before == 1
    np.testing.assert_allclose(obs[:20], np.clip(reads[-1], 0.0, 10.0), atol=1e-6)
    d = float(np.linalg.norm(info["target_m"] - info["position_m"]))
    assert abs(float(obs[23]) - d) < 1e-3  # the observation already points at the new goal


def test_timeout_truncates_with_penalty():
    env = NavEnv(scenario="env1", task="air-water", max_steps=5)
    env.reset(seed=0)
    for _ in range(5):
        obs, r, term, trunc, info = env.step(np.array([-1.0, 0.0, 0.0]))
    assert trunc and not term and r == -10.0


def test_domain_randomisation_draws_procedural_scenarios():
    env = NavEnv(scenario="env1", mode="train", randomize_scenarios=3)
    names = set()
    for s in range(8):
        env.reset(seed=s)
        names.add(env.scenario.name)
    assert len(names) >= 2 and "env2" not in names


def test_vector_env_steps_in_parallel():
    venv = make_vec_env(2, scenario="env1", task="air-water")
    try:
        obs, _ = venv.reset(seed=0)
        assert obs.shape == (2, 26)
        obs, r, term, trunc, _ = venv.step(np.zeros((2, 3), dtype=np.float32))
        assert obs.shape == (2, 26) and r.shape == (2,)
    finally:
        venv.close()


def test_near_goals_are_drawn_in_the_shell_around_the_start():
    env = NavEnv(scenario="env1", mode="train", goal_max_distance_m=1.2)
    for s in range(20):
        obs, info = env.reset(seed=s)
        d = np.linalg.norm(info["target_m"] - info["position_m"])
        assert 1.0 - 1e-9 <= d <= 1.2 + 1e-9


def test_extra_scenarios_are_trained_in_too():
    env = NavEnv(scenario="env1", mode="train", extra_scenarios=["env2"], max_steps=5)
    seen = set()
    for seed in range(12):
        env.reset(seed=seed)
        seen.add(env.scenario.name)
    assert seen == {"env1", "env2"}
    with pytest.raises(ValueError, match="extra_scenarios"):
        NavEnv(extra_scenarios="env2")


def test_task_goal_fraction_gives_the_task_targets():
    env = NavEnv(scenario="env1", mode="train", task_goal_fraction=1.0, max_steps=5)
    targets = {tuple(env.scenario.task(t).target) for t in ("air-water", "water-air")}
    seen = set()
    for seed in range(8):
        env.reset(seed=seed)
        seen.add(tuple(env.target))
    assert seen == targets
    with pytest.raises(ValueError, match="task_goal_fraction"):
        NavEnv(task_goal_fraction=1.5)


def test_beside_fraction_puts_structures_beside_the_training_scenarios_endpoints():
    plain = NavEnv(scenario="env1", mode="train", randomize_scenarios=6, max_steps=5)
    beside = NavEnv(scenario="env1", mode="train", randomize_scenarios=6, beside_fraction=1.0, max_steps=5)
    added = 0
    for a, b in zip(plain._scenarios, beside._scenarios, strict=True):
        assert b.obstacles[:len(a.obstacles)] == a.obstacles
        added += len(b.obstacles) - len(a.obstacles)
        ends = [np.asarray(p) for t in b.tasks.values() for p in (t.start, t.target)]
        for ob in b.obstacles[len(a.obstacles):]:
            assert 0.6 - 1e-6 <= min(ob.signed_distance(q) for q in ends) < 0.8
    assert added > 0
    with pytest.raises(ValueError, match="beside_fraction"):
        NavEnv(beside_fraction=-0.1)
