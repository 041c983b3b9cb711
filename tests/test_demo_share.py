"""benchmarks/demo_share.py: `huauv demo` run per SITL seed, and the demo target judged per run."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("demo_share", ROOT / "benchmarks" / "demo_share.py")
demo_share = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(demo_share)


def _leg(task, outcome, policy, bba):
    return {"task": task, "outcome": outcome, "steps": policy + bba, "steps_by_mode": {"policy": policy, "bba": bba}}


def test_the_target_needs_both_legs_arrived_and_ninety_percent_each():
    good = {"per_leg": [_leg("air-water", "arrived", 180, 20), _leg("water-air", "arrived", 90, 10)]}
    assert demo_share.leg_shares(good) == [0.9, 0.9] and demo_share.meets_target(good)
    short = {"per_leg": [_leg("air-water", "arrived", 179, 21), _leg("water-air", "arrived", 100, 0)]}
    missed = {"per_leg": [_leg("air-water", "arrived", 200, 0), _leg("water-air", "timeout", 100, 0)]}
    one_leg = {"per_leg": [_leg("air-water", "arrived", 200, 0)]}
    assert not any(map(demo_share.meets_target, (short, missed, one_leg)))


def test_seed_lists_and_a_bad_one():
    assert demo_share.seed_list("0-3") == [0, 1, 2, 3] and demo_share.seed_list("4,7") == [4, 7]
    for bad in ("3-1", "a-b", "1,x"):
        with pytest.raises(ValueError, match="--seeds"):
            demo_share.seed_list(bad)


def test_one_seed_through_the_sitl(tmp_path, capsys):
    # the BBA alone: both legs arrive and no learned policy flies, so the target is not met
    out = tmp_path / "runs.json"
    assert demo_share.main(["--seeds", "3", "--policy", "bba", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "seed 3: air-water arrived 0 %, water-air arrived 0 %; both >= 90 %: no" in text
    assert "runs meeting the target 0/1; both legs arrived 1/1" in text
    (run,) = json.loads(out.read_text())
    assert run["seed"] == 3 and run["legs_arrived"] == 2
