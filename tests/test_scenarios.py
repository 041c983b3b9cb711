"""Scenario schema validation: one clear line per error, naming the file, key and reason."""

import numpy as np
import pytest

from sim.generator import generate_scenario
from sim.scenario import (
    ScenarioError,
    builtin_names,
    load_scenario,
    parse_scenario,
    scenario_to_toml,
)

GOOD = {
    "name": "t",
    "tank": {"size_xy": [10.0, 10.0], "floor_z": -1.5, "top_z": 4.5, "water_z": 0.0},
    "obstacle": [{"kind": "cylinder", "center": [2.0, 2.0], "radius": 0.6, "z": [-1.5, 4.5]}],
    "task": {"air-water": {"start": [0.0, 0.0, 2.5], "target": [3.6, -2.4, -1.0]}},
}


def write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def bad(tmp_path, text):
    p = write(tmp_path, text)
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(str(p))
    return msg


BASE = """name = "t"
[tank]
size_xy = [10.0, 10.0]
floor_z = -1.5
top_z = 4.5
water_z = 0.0
"""
TASK = """[task.air-water]
start = [0.0, 0.0, 2.5]
target = [3.6, -2.4, -1.0]
"""


def test_builtins_load_by_name_and_path():
    assert {"env1", "env2"} <= set(builtin_names())
    s = load_scenario("env1")
    assert len(s.obstacles) == 4
    assert load_scenario(s.source).name == "env1"


def test_missing_key(tmp_path):
    msg = bad(tmp_path, BASE.replace("floor_z = -1.5\n", ""))
    assert "tank.floor_z" in msg and "missing" in msg


def test_unknown_key(tmp_path):
    msg = bad(tmp_path, BASE + "colour = 3\n")
    assert "tank.colour" in msg and "unknown key" in msg


def test_obstacle_outside_tank(tmp_path):
    msg = bad(tmp_path, BASE + '[[obstacle]]\nkind = "cylinder"\ncenter = [7.0, 0.0]\nradius = 0.5\nz = [-1.5, 4.5]\n')
    assert "obstacle[0]" in msg and "outside the tank" in msg


def test_start_inside_obstacle(tmp_path):
    msg = bad(
        tmp_path,
        BASE + '[[obstacle]]\nkind = "cylinder"\ncenter = [0.0, 0.0]\nradius = 0.5\nz = [-1.5, 4.5]\n' + TASK,
    )
    assert "task.air-water.start" in msg and "overlaps" in msg


def test_bad_values(tmp_path):
    assert "must be a finite number" in bad(tmp_path, BASE.replace("top_z = 4.5", 'top_z = "high"'))
    assert "not valid TOML" in bad(tmp_path, "name = ")
    assert "no such file" in str(pytest.raises(ScenarioError, load_scenario, tmp_path / "nope.toml").value)


def test_cli_prints_one_line_and_no_traceback(tmp_path):
    import subprocess
    import sys

    p = write(tmp_path, BASE + "colour = 3\n")
    r = subprocess.run(
        [sys.executable, "-m", "huauv_stack.cli", "check-scenario", str(p)],
        capture_output=True, text=True, timeout=60,
    )
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "tank.colour" in lines[0]


@pytest.mark.parametrize("seed", range(10))
def test_generator_is_seeded_and_round_trips(seed):
    a, b = generate_scenario(seed), generate_scenario(seed)
    assert a.obstacles == b.obstacles
    assert len(a.obstacles) >= 4
    again = parse_scenario(__import__("tomllib").loads(scenario_to_toml(a)))
    assert again.obstacles == a.obstacles
    for t in a.tasks.values():
        assert a.is_free(np.asarray(t.start)) and a.is_free(np.asarray(t.target))


def test_generator_seeds_differ():
    assert generate_scenario(1).obstacles != generate_scenario(2).obstacles


def test_straight_paths_of_builtin_tasks_pass_an_obstacle():
    for name in ("env1", "env2"):
        s = load_scenario(name)
        for t in s.tasks.values():
            a, b = np.asarray(t.start), np.asarray(t.target)
            assert any(
                min(o.signed_distance(a + (b - a) * k) for k in np.linspace(0, 1, 400)) < 0
                for o in s.obstacles
            ), (name, t)


def test_parse_dict_good():
    s = parse_scenario(GOOD)
    assert s.tasks["air-water"].target == (3.6, -2.4, -1.0)
