"""What a new user sees (issue 15): every bad input is one line on stderr and exit 2, checked
before any long work; --version; help on every flag with its default; outputs only where asked
or under out/. Each check runs the real `huauv` command in a subprocess."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from huauv_stack.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]


def huauv(*args: str, cwd: Path | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "huauv_stack.cli", *args], cwd=cwd or ROOT, capture_output=True,
                          text=True, timeout=timeout)


def assert_one_line_error(r: subprocess.CompletedProcess, *words: str) -> str:
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert "Traceback" not in r.stderr and len(lines) == 1, r.stderr[-2000:]
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert "np.float64" not in lines[0] and "array(" not in lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def not_a_policy(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("policies")
    (d / "notes.npz").write_text("this is not a policy\n")
    (d / "row.json").write_text("{}\n")
    (d / "empty").mkdir()
    (d / "run").mkdir()
    (d / "run" / "progress.csv").write_text("episode\n")
    return {"npz": d / "notes.npz", "json": d / "row.json", "empty": d / "empty", "run": d / "run"}


def test_version():
    r = huauv("--version")
    assert r.returncode == 0 and r.stdout.startswith("huauv 0.1.0"), r.stdout + r.stderr


@pytest.mark.parametrize("kind, words", [("npz", ["not a policy file"]), ("json", ["not a policy file"]),
                                         ("empty", ["empty folder"]), ("run", ["without policy.npz", "progress.csv"])])
def test_eval_policy_that_is_not_a_policy(not_a_policy, kind, words):
    t0 = time.monotonic()
    r = huauv("eval", "--policy", str(not_a_policy[kind]), "--trials", "100")
    line = assert_one_line_error(r, str(not_a_policy[kind]), *words)
    assert line.startswith("huauv eval: error: --policy ")
    assert time.monotonic() - t0 < 30  # before the 100 trials (a few seconds each), not after


def test_eval_json_in_missing_folder_fails_before_the_trials():
    t0 = time.monotonic()
    r = huauv("eval", "--policy", "bba", "--trials", "100", "--json", "/no/such/dir/x.json")
    assert_one_line_error(r, "/no/such/dir/x.json", "does not exist")
    assert time.monotonic() - t0 < 30
    assert not Path("/no/such/dir").exists()


def test_eval_help_names_only_what_it_loads():
    r = huauv("eval", "--help")
    assert r.returncode == 0 and ".pt" not in r.stdout and ".onnx" in r.stdout


def test_fly_target_outside_the_tank():
    r = huauv("fly", "--target", "100,0,0", "--scenario", "env1")
    # env1's tank: 10 x 10 m, z from -1.5 to 4.5 m (sim/scenarios/env1.toml)
    assert_one_line_error(r, "--target (100, 0, 0) m", "outside the tank of env1", "x -5..5")


@pytest.mark.parametrize("args, words", [
    (["--target", "1,2"], ["--target", "X,Y,Z"]),
    (["--target", "1,0,0", "--max-steps", "0"], ["--max-steps must be >= 1"]),
    (["--target", "1,0,0", "--json", "/no/such/dir/m.json"], ["/no/such/dir", "does not exist"]),
    (["--target", "1,0,0", "--policy", "bundled:nope"], ["no bundled policy"]),
    (["--task", "air-water"], ["--task needs --scenario"]),
])
def test_fly_bad_input(args, words):
    assert_one_line_error(huauv("fly", *args), *words)


def test_fly_bba_glide_no_autopilot(tmp_path):
    """`fly --policy bba-glide` used to be a traceback. Without an autopilot it now gives up after
    --connect-timeout (exit 1, link_lost), writes its tlog under out/fly/ of the current folder
    (nothing else there) and a summary JSON with null, never NaN, for the distances it never
    measured; the log shows the target as plain numbers."""
    summary = tmp_path / "m.json"
    r = huauv("fly", "--policy", "bba-glide", "--target", "1,0,-1", "--connect-timeout", "0.3", "--json",
              str(summary), "--mavlink", "udpout:127.0.0.1:9", cwd=tmp_path)
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert "target (1, 0, -1) m" in r.stderr and "np.float64" not in r.stderr
    m = json.loads(summary.read_text(), parse_constant=lambda c: pytest.fail(f"{c} in the summary JSON"))
    assert m["outcome"] == "link_lost" and m["policy"] == "bba-glide"
    assert m["final_distance_ekf_m"] is None and m["final_distance_autopilot_m"] is None
    made = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    assert len(made) == 2 and made[0] == "m.json" and made[1].startswith("out/fly/fly-") and made[1].endswith(".tlog")


def test_demo_bad_input_before_anything_starts(tmp_path):
    assert_one_line_error(huauv("demo", "--speedup", "fast", "--out", str(tmp_path)), "--speedup")
    assert_one_line_error(huauv("demo", "--policy", str(tmp_path), "--out", str(tmp_path / "d")), "empty folder")
    assert not (tmp_path / "d").exists()


def test_plot_training_bad_run(tmp_path, not_a_policy):
    assert_one_line_error(huauv("plot-training", str(tmp_path)), "without progress.csv")
    assert_one_line_error(huauv("plot-training", str(not_a_policy["run"])), "not a training progress.csv")
    assert_one_line_error(huauv("plot-training", "bundled:nope"), "bundled:nope")


NOT_HERE = ("sitl",)  # commands/sitl.py is held by its own issue's engineer (issue 15's report)


def _flags(parser: argparse.ArgumentParser):
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        if name in NOT_HERE:
            continue
        for a in p._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            yield name, p, a


def test_every_flag_has_help_and_its_default():
    parser = build_parser()
    missing, no_default = [], []
    for name, p, a in _flags(parser):
        if not a.help:
            missing.append(f"{name} {a.option_strings or a.dest}")
            continue
        if a.option_strings and a.default not in (None, False):
            if "default" not in p._get_formatter()._expand_help(a).lower():
                no_default.append(f"{name} {a.option_strings[0]}")
    assert not missing, f"flags without help: {missing}"
    assert not no_default, f"flags whose help hides the default: {no_default}"


def test_bench_help_says_what_each_target_measures():
    r = huauv("bench", "--help")
    assert r.returncode == 0
    from huauv_stack.commands.bench import NAMES

    for n in NAMES:
        line = next((ln for ln in r.stdout.splitlines() if ln.strip().startswith(n + " ")), "")
        assert len(line.split()) > 6, f"bench --help says nothing of {n}: {line!r}"
