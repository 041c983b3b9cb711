"""The training recipes in benchmarks/recipes/ are valid `huauv train --config` files for the
algorithms they are written for, and bundled_single.toml is bundled.toml plus the LSTM mode.

Since session 21 the bundled recipe is session 20's squeeze + rotate probe; the recipe bundled
in sessions 14-20 is kept as probe_wide(_single).toml, the base every probe of sessions 15-20
changed one or two things of."""

from pathlib import Path

import pytest

from huauv_stack.commands.train import _check_env_kwargs, _imitation, _read_config_file
from huauv_stack.learn.agents import algo_module
from huauv_stack.learn.agents.common import config_from_dict

RECIPES = Path(__file__).resolve().parents[1] / "benchmarks" / "recipes"
ALL = ("td3-lstm", "sac-lstm", "ddpg-mlp", "sac-mlp")
CASES = [("bundled.toml", a) for a in ALL] + [("bundled_single.toml", a) for a in ("td3-lstm", "sac-lstm")]


@pytest.mark.parametrize(("recipe", "algo"), CASES)
def test_recipe_loads_for_its_algorithms(recipe, algo):
    agent, env, imitation = _read_config_file(str(RECIPES / recipe))
    cfg = config_from_dict(algo_module(algo).Config, agent, recipe)
    _check_env_kwargs(env, recipe)
    assert _imitation(imitation, recipe)["demonstrator"] == "bba-glide-squeeze"
    assert _imitation(imitation, recipe)["rotation_beams"] == 2
    assert cfg.train_every == 4
    if recipe == "bundled_single.toml":
        assert cfg.mode == "single"


def test_single_recipe_is_bundled_plus_the_lstm_mode():
    base = _read_config_file(str(RECIPES / "bundled.toml"))
    single = _read_config_file(str(RECIPES / "bundled_single.toml"))
    assert single[0].pop("mode") == "single"
    assert single == base


def test_mlp_agents_refuse_the_lstm_mode():
    agent, _, _ = _read_config_file(str(RECIPES / "bundled_single.toml"))
    with pytest.raises(ValueError, match="unknown key 'mode'"):
        config_from_dict(algo_module("ddpg-mlp").Config, agent, "bundled_single.toml")


@pytest.mark.parametrize("algo", ["ddpg-mlp", "sac-mlp"])
def test_paper_mlp_recipe_is_the_lstm_paper_recipe_without_the_mode(algo):
    """The MLP baselines' -paper recipe: pure RL (binary reward, no imitation, the paper's
    defaults: one gradient step per env step), the same env machinery as the -paper LSTM runs."""
    lstm = _read_config_file(str(RECIPES.parents[1] / "huauv_stack" / "bundled" / "td3-lstm-paper" / "train.toml"))
    mlp = _read_config_file(str(RECIPES / "paper_mlp.toml"))
    assert lstm[0].pop("mode") == "single"
    assert mlp == lstm
    agent, env, imitation = mlp
    cfg = config_from_dict(algo_module(algo).Config, agent, "paper_mlp.toml")
    _check_env_kwargs(env, "paper_mlp.toml")
    assert env["reward"] == "binary" and not imitation
    assert cfg.train_every == 1 and cfg.gradient_steps == 1 and cfg.lr == 1e-3


@pytest.mark.parametrize("algo", ALL)
def test_every_bundled_student_was_taught_by_the_recipes_demonstrator(algo):
    """The same recipe for all four: each bundled student's train.toml (the file its run read)
    names the demonstrator the recipes name, with the recipes' imitation settings."""
    _, _, recipe_imitation = _read_config_file(str(RECIPES / "bundled.toml"))
    bundled = RECIPES.parents[1] / "huauv_stack" / "bundled" / algo / "train.toml"
    _, _, imitation = _read_config_file(str(bundled))
    assert imitation == recipe_imitation


@pytest.mark.parametrize("name,base_name,teacher,algos", [
    ("probe_near_single.toml", "probe_wide_single.toml", "bba-glide-near", ("td3-lstm", "sac-lstm")),
    ("probe_squeeze_single.toml", "probe_wide_single.toml", "bba-glide-squeeze", ("td3-lstm", "sac-lstm")),
    ("probe_roomy_single.toml", "probe_wide_single.toml", "bba-glide-roomy", ("td3-lstm", "sac-lstm")),
    ("probe_climb_single.toml", "bundled_single.toml", "bba-glide-climb", ("td3-lstm", "sac-lstm")),
    ("probe_climb.toml", "bundled.toml", "bba-glide-climb", ALL),
    ("probe_swift_single.toml", "bundled_single.toml", "bba-glide-swift", ("td3-lstm", "sac-lstm")),
    ("probe_swift.toml", "bundled.toml", "bba-glide-swift", ALL),
    ("probe_map_single.toml", "bundled_single.toml", "map", ("td3-lstm", "sac-lstm")),
    ("probe_map.toml", "bundled.toml", "map", ALL),
    ("probe_map_level_single.toml", "bundled_single.toml", "map-level", ("td3-lstm", "sac-lstm")),
    ("probe_map_level.toml", "bundled.toml", "map-level", ALL),
])
def test_a_probe_recipe_is_its_bundled_recipe_but_its_demonstrator(name, base_name, teacher, algos):
    base = _read_config_file(str(RECIPES / base_name))
    probe = _read_config_file(str(RECIPES / name))
    assert probe[2].pop("demonstrator") == teacher
    base[2].pop("demonstrator")
    assert probe == base
    for algo in algos:
        config_from_dict(algo_module(algo).Config, probe[0], name)


SELECTION = "--suite validation --trials-per-scenario 3 --with-scenario env1 --trials 10 --seed 1 --last 1"


@pytest.mark.parametrize("algo", ALL)
def test_every_bundled_student_was_chosen_the_same_way_over_three_seeds(algo):
    """One selection for all four (docs/decisions.md, "checkpoint choice"): each bundled
    student's SELECTION.md holds the command that chose it, over at least three seeds' runs."""
    import re

    text = (RECIPES.parents[1] / "huauv_stack" / "bundled" / algo / "SELECTION.md").read_text()
    command = text.split("```sh\n", 1)[1].split("\n```", 1)[0]
    assert SELECTION in command and command.endswith(f"--install {algo}")
    assert len(set(re.findall(r"/seed_(\d+) ", command))) >= 3


@pytest.mark.parametrize("name,key,value", [("probe_l1_single.toml", "bc_loss", "l1"),
                                            ("probe_jitter_single.toml", "heading_jitter_rad", 0.5),
                                            ("probe_rotate_single.toml", "rotation_beams", 2)])
def test_a_session_17_probe_is_the_bundled_lstm_recipe_but_one_imitation_key(name, key, value):
    base = _read_config_file(str(RECIPES / "probe_wide_single.toml"))
    probe = _read_config_file(str(RECIPES / name))
    assert _imitation(probe[2], name)[key] == value
    assert probe[2].pop(key) == value
    assert probe == base


def test_the_squeeze_rotate_probe_is_the_squeeze_probe_plus_the_rotated_views():
    """Session 20's probe: the two session 17-18 probes' changes together, nothing else."""
    squeeze = _read_config_file(str(RECIPES / "probe_squeeze_single.toml"))
    rotate = _read_config_file(str(RECIPES / "probe_rotate_single.toml"))
    both = _read_config_file(str(RECIPES / "probe_squeeze_rotate_single.toml"))
    assert _imitation(both[2], "probe_squeeze_rotate_single.toml")["rotation_beams"] == 2
    assert both[2].pop("rotation_beams") == rotate[2].pop("rotation_beams") == 2
    assert both == squeeze
    assert rotate[2].pop("demonstrator") == "bba-glide-wide" and both[2].pop("demonstrator") == "bba-glide-squeeze"
    assert both == rotate
    for algo in ("td3-lstm", "sac-lstm"):
        config_from_dict(algo_module(algo).Config, both[0], "probe_squeeze_rotate_single.toml")


def test_the_bundled_recipe_is_the_squeeze_rotate_probe_and_the_sessions_14_to_20_recipe_is_kept():
    """Adopted in session 21: bundled(_single).toml hold the settings of the squeeze + rotate probe
    files the bundled students were trained from, and differ from the recipe they replaced (kept
    as probe_wide(_single).toml, the wide teacher without rotated views) in those two keys only."""
    for probe_name, base_name, old_name, algos in (
            ("probe_squeeze_rotate.toml", "bundled.toml", "probe_wide.toml", ("ddpg-mlp", "sac-mlp")),
            ("probe_squeeze_rotate_single.toml", "bundled_single.toml", "probe_wide_single.toml",
             ("td3-lstm", "sac-lstm"))):
        base = _read_config_file(str(RECIPES / base_name))
        probe = _read_config_file(str(RECIPES / probe_name))
        old = _read_config_file(str(RECIPES / old_name))
        assert probe == base
        assert probe[2].pop("rotation_beams") == 2
        assert probe[2].pop("demonstrator") == "bba-glide-squeeze"
        assert old[2].pop("demonstrator") == "bba-glide-wide" and "rotation_beams" not in old[2]
        assert probe == old
        for algo in algos:
            config_from_dict(algo_module(algo).Config, probe[0], probe_name)


def test_the_ties_probe_is_the_swift_probe_plus_the_tie_copies():
    """Session 26: probe_ties_single.toml is probe_swift_single.toml with tie_beams = 2 and
    nothing else (docs/agents.md, "Ties of sides")."""
    base = _read_config_file(str(RECIPES / "probe_swift_single.toml"))
    probe = _read_config_file(str(RECIPES / "probe_ties_single.toml"))
    assert _imitation(probe[2], "probe_ties_single.toml")["tie_beams"] == 2
    assert probe[2].pop("tie_beams") == 2
    assert probe == base
    for algo in ("td3-lstm", "sac-lstm"):
        config_from_dict(algo_module(algo).Config, probe[0], "probe_ties_single.toml")


def test_the_one_beam_ties_probe_is_the_ties_probe_with_one_copy_each_way():
    """Session 27: probe_ties1_single.toml is probe_ties_single.toml with tie_beams = 1 instead
    of 2 and nothing else (docs/agents.md, "Ties of sides")."""
    two = _read_config_file(str(RECIPES / "probe_ties_single.toml"))
    one = _read_config_file(str(RECIPES / "probe_ties1_single.toml"))
    assert _imitation(one[2], "probe_ties1_single.toml")["tie_beams"] == 1
    assert one[2].pop("tie_beams") == 1 and two[2].pop("tie_beams") == 2
    assert one == two
    for algo in ("td3-lstm", "sac-lstm"):
        config_from_dict(algo_module(algo).Config, one[0], "probe_ties1_single.toml")
