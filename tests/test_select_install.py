"""benchmarks/select_checkpoint.py --install: what lands beside the chosen weights, including
for a run whose --config is the installed train.toml itself (the Table II runs train from
benchmarks/table2/NAME/train.toml; copying a file onto itself raised SameFileError and left
COMMAND and SELECTION.md unwritten)."""

import argparse
import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("select_checkpoint", ROOT / "benchmarks" / "select_checkpoint.py")
select_checkpoint = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(select_checkpoint)


def _run(tmp_path: Path, config: Path) -> Path:
    run = tmp_path / "run"
    (run / "policies").mkdir(parents=True)
    (run / "policies" / "episode_00025.npz").write_bytes(b"weights")
    (run / "progress.csv").write_text("episode,global_step\n25,100\n")
    argv = [".venv/bin/huauv", "train", "--algo", "td3-lstm", "--seed", "0", "--config", str(config)]
    (run / "config.json").write_text(json.dumps({"argv": argv}))
    return run


def _args(tmp_path: Path, run: Path) -> argparse.Namespace:
    return argparse.Namespace(install="t2-policy", install_dir=tmp_path / "installed", runs=[run], suite=None,
                              scenario="env2", trials=20, seed=1, last=0, with_scenario=None,
                              trials_per_scenario=1)


def test_install_writes_weights_command_and_selection(tmp_path):
    recipe = tmp_path / "recipe.toml"
    recipe.write_text("train_every = 4\n")
    run = _run(tmp_path, recipe)
    best = {"policy": str(run / "policies" / "episode_00025.npz")}
    select_checkpoint.install(best, run, _args(tmp_path, run), "the table")
    dest = tmp_path / "installed" / "t2-policy"
    assert (dest / "policy.npz").read_bytes() == b"weights"
    assert (dest / "train.toml").read_text() == "train_every = 4\n"
    assert "--config" in (dest / "COMMAND").read_text() and "the table" in (dest / "SELECTION.md").read_text()


def test_install_over_the_runs_own_config_keeps_it(tmp_path):
    dest = tmp_path / "installed" / "t2-policy"
    dest.mkdir(parents=True)
    (dest / "train.toml").write_text("mode = 'single'\n")
    run = _run(tmp_path, dest / "train.toml")
    best = {"policy": str(run / "policies" / "episode_00025.npz")}
    select_checkpoint.install(best, run, _args(tmp_path, run), "the table")
    assert (dest / "train.toml").read_text() == "mode = 'single'\n"
    assert (dest / "COMMAND").exists() and (dest / "SELECTION.md").exists()


def test_a_runs_config_is_found_in_the_checkout_it_ran_in_and_its_absence_stops_the_install(tmp_path):
    """A run made in another checkout names its --config relative to that checkout's folder: the
    install reads it there (the run folder less its --out), and where no place has the file it
    stops before copying anything, naming the places it looked in."""
    import pytest

    other = tmp_path / "clone"
    run = other / "runs" / "algo" / "seed_0"
    run.mkdir(parents=True)
    (other / "recipes").mkdir()
    (other / "recipes" / "r.toml").write_text("[imitation]\n")
    argv = ["huauv", "train", "--out", "runs/algo/seed_0", "--config", "recipes/r.toml"]
    assert select_checkpoint.run_config_file(run, argv) == other / "recipes" / "r.toml"
    with pytest.raises(SystemExit, match="nothing was installed"):
        select_checkpoint.run_config_file(run, [*argv[:-1], "recipes/gone.toml"])
