"""The [imitation] table of `huauv train --config`: noisy demonstrations with noise-free labels,
behaviour cloning before RL, the TD3+BC actor term, DAgger labels; on the real env and agents."""

import json

import numpy as np
import pytest
import torch

from huauv_stack.cli import main
from huauv_stack.learn.agents import algo_module
from huauv_stack.learn.agents.common import ReplayBuffer, torch_load
from huauv_stack.learn.env import NavEnv, nav_context
from huauv_stack.learn.imitation import ImitationConfig, make_demonstrator
from huauv_stack.learn.trainer import DEMO_EPISODE_BASE, episode_seed, prefill_with_demonstrations

torch.set_num_threads(1)

TINY = """
start_steps = 0
batch_size = 16
buffer_size = 5000
[env]
max_steps = 12
[imitation]
demonstrator = "bba-glide"
action_noise = 0.3
bc_steps = 5
bc_steps_per_episode = 2
bc_weight = 1.0
dagger = true
scramble_features = [20, 21, 22]
heading_jitter_rad = 0.3
"""


def _write(tmp_path, text=TINY):
    cfg = tmp_path / "imit.toml"
    cfg.write_text(text)
    return str(cfg)


def test_noisy_demonstrations_keep_the_noise_free_labels():
    env = NavEnv(mode="train", max_steps=15)
    executed, labelled = ReplayBuffer(100, 26, 3), ReplayBuffer(100, 26, 3)
    steps = prefill_with_demonstrations(env, executed, 2, seed=3, imitation=ImitationConfig(action_noise=0.3),
                                        labelled=labelled)
    n = len(executed)
    assert steps == n == len(labelled) and n >= 2
    assert np.array_equal(executed.obs[:n], labelled.obs[:n])  # the same states
    # the executed actions carry noise of about the std asked for; the labels are the BBA's own
    diff = executed.act[:n] - labelled.act[:n]
    assert 0.1 < float(np.std(diff)) < 0.4
    bba = make_demonstrator("bba")
    bba.reset()
    first = labelled.episode[:n] == DEMO_EPISODE_BASE
    env2 = NavEnv(mode="train", max_steps=15)
    obs, info = env2.reset(seed=episode_seed(3, DEMO_EPISODE_BASE))
    assert np.allclose(bba.act(obs, nav_context(env2, info)), labelled.act[:n][first][0])


@pytest.mark.parametrize("algo", ["td3-lstm", "sac-mlp"])
def test_behaviour_cloning_fits_the_demonstrator(algo):
    """BC steps on labelled BBA data bring the actor's action error well below its start."""
    env = NavEnv(mode="train", max_steps=60)
    mod = algo_module(algo)
    cfg = mod.Config(batch_size=64, buffer_size=5000, lr=1e-3)
    agent = mod.Agent(26, 3, cfg, max_steps=1000, seed=0, obs_low=env.observation_space.low,
                      obs_high=env.observation_space.high)
    executed, labelled = ReplayBuffer(5000, 26, 3), ReplayBuffer(5000, 26, 3)
    prefill_with_demonstrations(env, executed, 6, seed=0, labelled=labelled)
    agent.use_demonstrations(labelled, bc_weight=1.0, q_weight=2.5)
    with torch.no_grad():
        before = float(np.mean([agent.bc_loss().item() for _ in range(5)]))
    for _ in range(300):
        agent.bc_step()
    with torch.no_grad():
        after = float(np.mean([agent.bc_loss().item() for _ in range(5)]))
    assert after < 0.35 * before, (before, after)


def test_imitation_run_records_its_config_and_resumes(tmp_path):
    out = tmp_path / "run"
    cfg = _write(tmp_path)
    args = ["train", "--algo", "td3-lstm", "--episodes", "2", "--out", str(out), "--config", cfg, "--demos", "2",
            "--checkpoint-every", "1", "--no-progress", "--no-tensorboard"]
    assert main(args) == 0
    meta = json.loads((out / "config.json").read_text())
    assert meta["imitation"]["demonstrator"] == "bba-glide" and meta["imitation"]["dagger"] is True
    ck = torch_load(out / "checkpoint.pt")
    lab = ck["labelled"]["episode"].numpy()
    # demonstration labels, then DAgger labels for the learner's own two episodes
    assert (lab >= DEMO_EPISODE_BASE).sum() >= 2 and set(lab[lab < DEMO_EPISODE_BASE].tolist()) == {0, 1}
    from huauv_stack.learn.imitation import COPY_EPISODE_OFFSET  # and the DAgger states' relabelled copies

    assert {0, 1} <= set((lab[lab >= COPY_EPISODE_OFFSET] - COPY_EPISODE_OFFSET).tolist())
    assert (out / "policies" / "episode_00001.npz").is_file() and (out / "policies" / "episode_00002.npz").is_file()
    # a run saved before the bc_loss field resumes: the field takes its default, the old behaviour
    assert meta["imitation"]["bc_loss"] == "mse"
    del meta["imitation"]["bc_loss"]
    (out / "config.json").write_text(json.dumps(meta))
    assert main(["train", "--out", str(out), "--resume", "--config", cfg, "--no-progress", "--no-tensorboard"]) == 0
    # a different [imitation] table on resume is refused with the reason
    other = _write(tmp_path, TINY.replace("bc_weight = 1.0", "bc_weight = 2.0"))
    assert main(["train", "--out", str(out), "--resume", "--config", other, "--no-progress"]) == 2


@pytest.mark.parametrize("algo", ["td3-lstm", "sac-mlp"])
def test_l1_cloning_takes_the_majority_side_of_split_labels(algo):
    """Labels split 65/35 between a full-rate turn right and left for the same observations
    (the demonstrator at a near-tie): the squared error fits their mean, 0.3, a slow turn;
    the absolute error their median, the right turn."""
    env = NavEnv(mode="train", max_steps=60)
    mod = algo_module(algo)
    labelled = ReplayBuffer(4000, 26, 3)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    for i in range(4000):
        right = rng.random() < 0.65
        labelled.add(obs, np.array([0.0, 0.0, 1.0 if right else -1.0], np.float32), 0.0, obs, False, 0, i)
    yaw = {}
    for norm in ("mse", "l1"):
        agent = mod.Agent(26, 3, mod.Config(batch_size=64, buffer_size=4000), max_steps=1000, seed=0,
                          obs_low=env.observation_space.low, obs_high=env.observation_space.high)
        agent.use_demonstrations(labelled, bc_weight=1.0, q_weight=0.0, norm=norm)
        for _ in range(400):
            agent.bc_step()
        one = torch.from_numpy(obs[None, None] if agent.arch == "lstm" else obs[None])
        x = (one - agent._offset_t) * agent._scale_t
        with torch.no_grad():
            yaw[norm] = float(agent.actor_mean(x).reshape(-1)[2])
    assert abs(yaw["mse"] - 0.3) < 0.15 and yaw["l1"] > 0.8, yaw
    with pytest.raises(ValueError, match="bc_loss"):
        agent.use_demonstrations(labelled, 1.0, 0.0, norm="l2")


def test_heading_jitter_adds_a_relabelled_copy_of_every_labelled_state():
    """heading_jitter_rad: each demonstration state comes back once more with its heading error
    moved by at most the jitter, the ranges unchanged, labelled with the demonstrator's own
    answer for the copy; the copies are the same on a second run (resume)."""
    from huauv_stack.companion.observation import HEADING_INDEX
    from huauv_stack.learn.imitation import COPY_EPISODE_OFFSET

    imit = ImitationConfig(demonstrator="bba-glide-wide", heading_jitter_rad=0.4)
    runs = []
    for _ in range(2):
        env = NavEnv(mode="train", max_steps=40)
        executed, labelled = ReplayBuffer(1000, 26, 3), ReplayBuffer(1000, 26, 3)
        prefill_with_demonstrations(env, executed, 2, seed=5, imitation=imit, labelled=labelled)
        runs.append(labelled)
    lab = runs[0]
    n = len(lab)
    orig, copy = lab.episode[:n] < COPY_EPISODE_OFFSET, lab.episode[:n] >= COPY_EPISODE_OFFSET
    assert orig.sum() == copy.sum() == len(executed) and copy.sum() >= 2
    for ep in set(lab.episode[:n][orig].tolist()):
        a, b = lab.obs[:n][lab.episode[:n] == ep], lab.obs[:n][lab.episode[:n] == ep + COPY_EPISODE_OFFSET]
        assert np.array_equal(a[:, :HEADING_INDEX], b[:, :HEADING_INDEX])  # ranges, previous action, distance
        moved = np.abs(np.remainder(b[:, HEADING_INDEX] - a[:, HEADING_INDEX] + np.pi, 2 * np.pi) - np.pi)
        assert moved.max() <= 0.4 + 1e-5 and moved.mean() > 0.05
        assert np.array_equal(lab.step[:n][lab.episode[:n] == ep + COPY_EPISODE_OFFSET], np.arange(len(b)))
    assert np.array_equal(runs[0].obs[:n], runs[1].obs[:n]) and np.array_equal(runs[0].act[:n], runs[1].act[:n])
    # a copy's label is the demonstrator's answer to the copy, which differs from the original's somewhere
    assert not np.array_equal(lab.act[:n][orig], lab.act[:n][copy])


def test_a_rotated_copy_is_the_view_after_a_yaw_in_place_in_the_real_env():
    """rotated(obs, sensor, k) against the simulator: the vehicle put at the same place yawed by k
    LIDAR beam spacings reads the same ranges on the beams the ring keeps, and the heading error
    falls by the yaw (noise off, true localization)."""
    from controllers.beams import beam_angles_rad
    from huauv_stack.companion.observation import HEADING_INDEX
    from huauv_stack.learn.imitation import rotated

    env = NavEnv(scenario="env1", task="air-water", mode="eval", sensor_noise=False, localization="truth")
    where = {"start": (1.0, -1.0, 2.5), "target": (3.6, -2.4, -1.0)}  # beside env1's column, in air
    obs, info = env.reset(seed=0, options={**where, "yaw_rad": 0.0})
    sensor = nav_context(env, info).range_sensor
    assert sensor == "lidar" and obs[:20].min() < 1.0  # the column in view
    ang = beam_angles_rad(sensor)
    spacing = float(ang[-1] - ang[0]) / (len(ang) - 1)
    for k in (1, -2):
        seen, _ = env.reset(seed=0, options={**where, "yaw_rad": k * spacing})
        view = rotated(obs, sensor, k)
        kept = slice(0, 20 - k) if k > 0 else slice(-k, 20)
        assert np.allclose(view[kept], seen[kept], atol=0.02), (k, view[:20], seen[:20])
        assert np.isclose(view[HEADING_INDEX], seen[HEADING_INDEX], atol=1e-4)


def test_rotation_beams_adds_a_relabelled_view_of_every_labelled_state():
    from huauv_stack.learn.imitation import COPY_EPISODE_OFFSET

    imit = ImitationConfig(demonstrator="bba-glide-wide", rotation_beams=2)
    env = NavEnv(mode="train", max_steps=40)
    executed, labelled = ReplayBuffer(1000, 26, 3), ReplayBuffer(1000, 26, 3)
    prefill_with_demonstrations(env, executed, 2, seed=5, imitation=imit, labelled=labelled)
    n = len(labelled)
    copy = labelled.episode[:n] >= COPY_EPISODE_OFFSET
    assert copy.sum() == len(executed) == n - copy.sum()
    # every copy is a view of its source state turned by 1 or 2 beams: the ranges, shifted
    src, cp = labelled.obs[:n][~copy], labelled.obs[:n][copy]
    shifted = [any(np.array_equal(c[2:18], np.roll(o[:20], -k)[2:18]) for k in (-2, -1, 1, 2))
               for o, c in zip(src, cp, strict=True)]
    assert np.mean(shifted) == 1.0


def test_tie_beams_adds_the_turned_views_of_every_tie_of_sides_and_the_teacher_commits_along_them():
    """tie_beams: a state where the demonstrator, turned one beam either way, turns in place to
    opposite sides comes back 2K times, turned 1..K beams each way; the labels on each side keep
    to that side (the teacher commits: the side it turns to gets cheaper), and a state that is no
    tie gets no copy. The teacher's own states in env1 air-to-water, EKF, its column in the way."""
    from huauv_stack.companion.observation import MAX_YAW_STEP_RAD, scale_action
    from huauv_stack.learn.evaluation import fly_trial, trial_env
    from huauv_stack.learn.imitation import relabelled_copies, rotated, side_tie

    teacher = make_demonstrator("bba-glide-swift")
    env = trial_env("env1", "air-water", "ekf")
    states = []

    def act(obs, info):
        ctx = nav_context(env, info)
        states.append((obs.copy(), ctx))
        return teacher.act(obs, ctx)

    teacher.reset()
    assert fly_trial(env, act, 0).info["arrived"]
    tied = [side_tie(teacher, o, c) is not None for o, c in states]
    ties = [s for s, t in zip(states, tied, strict=True) if t]
    assert 1 <= len(ties) < len(states) // 10
    imit = ImitationConfig(demonstrator="bba-glide-swift", tie_beams=2)
    plain = [s for s, t in zip(states, tied, strict=True) if not t]
    assert relabelled_copies(teacher, plain, imit, 0, 0) == []
    for obs, ctx in ties:
        copies = relabelled_copies(teacher, [(obs, ctx)], imit, 0, 0)
        assert [c[0].tobytes() for c in copies] == [rotated(obs, ctx.range_sensor, k).tobytes()
                                                     for k in (-1, 1, -2, 2)]
        yaws = [scale_action(label).yaw_change_rad for _, label in copies]
        right, left = side_tie(teacher, obs, ctx)
        assert yaws[0] == right and yaws[1] == left  # the tie itself, one beam each way
        assert np.sign(yaws[2]) == np.sign(right) and np.sign(yaws[3]) == np.sign(left)
        assert min(abs(y) for y in yaws) > MAX_YAW_STEP_RAD / 2


def test_bad_imitation_tables_are_one_line_errors(tmp_path, capsys):
    out = str(tmp_path / "r")
    cfg = _write(tmp_path, TINY.replace("dagger = true", "daggr = true"))
    assert main(["train", "--algo", "sac-mlp", "--out", out, "--config", cfg, "--demos", "1"]) == 2
    assert "daggr" in capsys.readouterr().err
    cfg = _write(tmp_path, TINY.replace("dagger = true", 'dagger = true\nbc_loss = "huber"'))
    assert main(["train", "--algo", "sac-mlp", "--out", out, "--config", cfg, "--demos", "1"]) == 2
    assert "bc_loss" in capsys.readouterr().err
    cfg = _write(tmp_path, TINY.replace("heading_jitter_rad = 0.3", "heading_jitter_rad = 4.0"))
    assert main(["train", "--algo", "sac-mlp", "--out", out, "--config", cfg, "--demos", "1"]) == 2
    assert "heading_jitter_rad" in capsys.readouterr().err
    cfg = _write(tmp_path, TINY.replace('"bba-glide"', '"astar"'))
    assert main(["train", "--algo", "sac-mlp", "--out", out, "--config", cfg, "--demos", "1"]) == 2
    assert "demonstrator" in capsys.readouterr().err
    cfg = _write(tmp_path)
    assert main(["train", "--algo", "sac-mlp", "--out", out, "--config", cfg]) == 2  # bc_steps without --demos
    assert "--demos" in capsys.readouterr().err


def test_init_starts_from_another_runs_learner(tmp_path, capsys):
    """--init: a run in env2 that starts from an env1 run's learner (Table II's "Both")."""
    cfg = tmp_path / "plain.toml"
    cfg.write_text("start_steps = 1000\nbatch_size = 16\nbuffer_size = 5000\n[env]\nmax_steps = 10\n")
    a, b = tmp_path / "a", tmp_path / "b"
    common = ["--algo", "sac-mlp", "--episodes", "1", "--config", str(cfg), "--no-progress", "--no-tensorboard"]
    assert main(["train", *common, "--out", str(a), "--seed", "1"]) == 0
    # no gradient step happens in b (start_steps > its steps): its policy is a's, not a fresh one
    assert main(["train", *common, "--out", str(b), "--seed", "2", "--scenario", "env2", "--init", str(a)]) == 0
    pa, pb = np.load(a / "policy.npz"), np.load(b / "policy.npz")
    assert all(np.array_equal(pa[k], pb[k]) for k in pa.files if k.startswith("p/"))
    assert json.loads((b / "config.json").read_text())["init"] == str(a)
    # a missing source and a source of another algorithm are one-line errors
    assert main(["train", *common, "--out", str(tmp_path / "c"), "--init", str(tmp_path / "nope")]) == 2
    assert "--init" in capsys.readouterr().err
    other = [*common[:1], "ddpg-mlp", *common[2:]]
    assert main(["train", *other, "--out", str(tmp_path / "d"), "--init", str(a)]) == 2
    assert "--init" in capsys.readouterr().err


def test_scrambled_previous_action_breaks_the_copycat_shortcut():
    """Cloned on noise-free BBA data, whose previous action predicts the next one, a learner
    leans on the previous-action features; with them scrambled in the BC input it does not."""
    env = NavEnv(mode="train", max_steps=80)
    mod = algo_module("sac-mlp")
    executed, labelled = ReplayBuffer(5000, 26, 3), ReplayBuffer(5000, 26, 3)
    prefill_with_demonstrations(env, executed, 8, seed=0, labelled=labelled)
    n = len(labelled)
    probe = torch.from_numpy(labelled.obs[:n])
    rng = np.random.default_rng(0)
    sens = {}
    for scramble in ((), (20, 21, 22)):
        agent = mod.Agent(26, 3, mod.Config(batch_size=64, buffer_size=5000), max_steps=1000, seed=0,
                          obs_low=env.observation_space.low, obs_high=env.observation_space.high)
        agent.use_demonstrations(labelled, bc_weight=1.0, q_weight=0.0, scramble=scramble)
        for _ in range(600):
            agent.bc_step()
        x = (probe - agent._offset_t) * agent._scale_t
        other = x.clone()
        other[:, 20:23] = torch.from_numpy(rng.uniform(-1, 1, (n, 3)).astype(np.float32))
        with torch.no_grad():
            sens[scramble] = float((agent.actor_mean(x) - agent.actor_mean(other)).abs().mean())
    assert sens[(20, 21, 22)] < 0.5 * sens[()], sens
    with pytest.raises(ValueError, match="scramble_features"):
        agent.use_demonstrations(labelled, 1.0, 0.0, scramble=(26,))
