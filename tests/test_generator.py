"""The procedural generator and its suites (issue 16, docs/scenarios.md): determinism, disjoint
seed ranges, every suite scenario valid, clear at its endpoints, reachable, compiled and stepped
in MuJoCo without warnings; the mix of features; walls across the start-to-target line."""

import collections
import math
import tomllib

import numpy as np
import pytest

from huauv_stack.companion.observation import COLLISION_RANGE_M
from sim.generator import (
    BESIDE_CLEARANCE_M,
    ENDPOINT_CLEARANCE_M,
    FEATURES,
    PAPER_TANK,
    SUITES,
    crosses_segment,
    generate,
    generate_scenario,
    reachable,
    signed_distances_m,
    suite_of_seed,
    suite_scenarios,
)
from sim.model import build_model
from sim.scenario import Box, Cylinder, Pipe, Scenario, Tank, Task, load_scenario, parse_scenario, scenario_to_toml
from sim.simulator import SimConfig, Simulator

EVAL_SUITES = ("validation", "test")


@pytest.fixture(scope="module")
def generated():
    return {name: [generate(s) for s in SUITES[name].seeds] for name in EVAL_SUITES}


def is_wall(ob) -> bool:
    """A wall face: a box at most 0.5 m thick and at least 1.5 m long (a pontoon is thicker)."""
    return isinstance(ob, Box) and ob.size[1] <= 0.5 and ob.size[0] >= 1.5


def test_same_seed_same_scenario_byte_for_byte():
    for seed in (0, 1000, 500_000, 900_017):
        a, b = generate(seed), generate(seed)
        assert scenario_to_toml(a.scenario) == scenario_to_toml(b.scenario)
        assert a.features == b.features
    assert scenario_to_toml(generate_scenario(900_000)) != scenario_to_toml(generate_scenario(900_001))


def test_suites_have_disjoint_documented_seed_ranges():
    names = list(SUITES)
    assert names == ["train", "validation", "test"]
    for i, a in enumerate(names):
        sa = SUITES[a]
        assert set(sa.seeds) <= set(sa.reserved)
        for b in names[i + 1:]:
            assert not set(sa.reserved) & set(SUITES[b].reserved), (a, b)
    assert len(SUITES["test"].seeds) >= 50 and len(SUITES["validation"].seeds) >= 30
    # the env's randomize_scenarios=N trains over seeds 1000 + i: the train suite's
    assert all(suite_of_seed(1000 + i) == "train" for i in (0, 1999, 10_000))
    assert suite_of_seed(SUITES["test"].first_seed) == "test" and suite_of_seed(0) is None
    assert [s.name for s in suite_scenarios("test", 3)] == ["proc900000", "proc900001", "proc900002"]
    with pytest.raises(ValueError, match="unknown suite"):
        suite_scenarios("env2")


def test_env2_is_in_no_suite(generated):
    env2 = load_scenario("env2")
    for name in EVAL_SUITES:
        for g in generated[name]:
            assert g.scenario.name != "env2" and g.scenario.obstacles != env2.obstacles
    train = [generate(s).scenario for s in SUITES["train"].seeds[:50]]
    assert all(s.obstacles != env2.obstacles for s in train)


@pytest.mark.parametrize("name", EVAL_SUITES)
def test_every_suite_scenario_validates_with_clear_reachable_endpoints(generated, name):
    for g in generated[name]:
        s = g.scenario
        again = parse_scenario(tomllib.loads(scenario_to_toml(s)), source="again")
        assert again.obstacles == s.obstacles and again.tank == s.tank
        assert set(s.tasks) == {"air-water", "water-air"}
        w = s.tank.water_z
        assert s.tasks["air-water"].start[2] > w > s.tasks["air-water"].target[2]
        assert s.tasks["water-air"].start[2] < w < s.tasks["water-air"].target[2]
        for t in s.tasks.values():
            for p in (t.start, t.target):
                d_obs = min((o.signed_distance(np.asarray(p)) for o in s.obstacles), default=math.inf)
                assert d_obs >= ENDPOINT_CLEARANCE_M - 1e-3, (s.name, p, d_obs)
                assert s.clearance(np.asarray(p)) >= 0.5 - 1e-9, (s.name, p)
        assert reachable(s), s.name
        assert len(s.obstacles) >= 4


@pytest.mark.parametrize("name", EVAL_SUITES)
def test_every_suite_scenario_compiles_and_steps_in_mujoco_without_warnings(generated, name):
    for g in generated[name]:
        s = g.scenario
        build_model(s)
        sim = Simulator(s, SimConfig(nav_sensors=False))
        for t in s.tasks.values():
            sim.reset(t.start)
            ranges, _kind = sim.obs_ranges()
            assert float(ranges.min()) > COLLISION_RANGE_M, (s.name, t.start)  # no collision at the start
            sim.set_rotor_command([sim.p.hover_rotor_speed_air_radps()] * 4)
            sim.step(0.5)
            assert sim.check_warnings() == {}, s.name
            assert np.all(np.isfinite(sim.d.qpos))


def test_feature_mix_over_the_test_suite(generated):
    kinds = collections.Counter(f.kind for g in generated["test"] for f in g.features)
    across = collections.Counter(f.kind for g in generated["test"] for f in g.features if f.role.startswith("across"))
    print("features over the test suite:", dict(kinds), "across a line:", dict(across))
    assert set(kinds) == set(FEATURES)
    # measured on the 60 test scenarios: pile_field 12, narrow_gap 12, the others 25 to 51
    assert min(kinds[k] for k in FEATURES) >= 10
    for k in ("wall", "half_wall", "underwater_wall", "narrow_gap"):  # the wall faces, across a line
        assert across[k] >= 5, k
    assert across["floating"] >= 1  # 3 on test: most pontoons there would touch a wall
    tanks = [g.scenario.tank for g in generated["test"]]
    assert sum(t == PAPER_TANK for t in tanks) >= 5 and sum(t != PAPER_TANK for t in tanks) >= 35
    assert max(max(t.size_xy) for t in tanks) >= 18.0 and min(min(t.size_xy) for t in tanks) <= 8.0
    assert max(t.water_z - t.floor_z for t in tanks) >= 2.5 and min(t.water_z - t.floor_z for t in tanks) <= 1.5
    assert all(max(t.size_xy) <= 20.0 and t.water_z - t.floor_z <= 3.0 for t in tanks)
    horiz = [math.dist(t.start[:2], t.target[:2]) for g in generated["test"] for t in g.scenario.tasks.values()]
    # long missions too: 10 m at 0.25 m/s is 200 of the 500 steps before any detour
    assert sum(h >= 10.0 for h in horiz) >= 5 and min(horiz) >= 2.0


def test_a_wall_crosses_the_start_target_line_in_most_scenarios(generated):
    for name in EVAL_SUITES:
        crossed = [
            {t: any(is_wall(o) and crosses_segment(o, task.start, task.target) for o in g.scenario.obstacles)
             for t, task in g.scenario.tasks.items()}
            for g in generated[name]
        ]
        frac_scn = sum(any(c.values()) for c in crossed) / len(crossed)
        frac_line = sum(sum(c.values()) for c in crossed) / (2 * len(crossed))
        print(f"{name}: a wall across a task's line in {frac_scn:.1%} of scenarios, {frac_line:.1%} of lines")
        # docs/scenarios.md: at least 55 % of scenarios and 40 % of task lines (test: 70.0 %,
        # 60.8 %; validation: 57.5 %, 45.0 %)
        assert frac_scn >= 0.55 and frac_line >= 0.40, name


def test_vectorised_distances_match_the_schema_ones():
    rng = np.random.default_rng(3)
    obs = [Cylinder((0.5, -1.0), 0.4, (-1.0, 2.0)), Box((1.0, 2.0, 0.5), (3.0, 0.3, 2.0), 37.0),
           Pipe((-3.0, 0.0, -0.5), (2.0, 3.0, 1.0), 0.2)]
    pts = rng.uniform(-4, 4, (500, 3))
    for o in obs:
        want = np.array([o.signed_distance(p) for p in pts])
        assert np.allclose(signed_distances_m(o, pts), want, atol=1e-9)


def test_reachability_sees_a_wall_that_closes_the_tank():
    tank = Tank((10.0, 10.0), -1.5, 4.5, 0.0)
    tasks = {"air-water": Task((-3.0, 0.0, 2.0), (3.0, 0.0, -1.0))}
    closed = Scenario("closed", tank, (Box((0.0, 0.0, 1.5), (0.3, 10.0, 6.0)),), tasks)
    gap = Scenario("gap", tank, (Box((0.0, -0.85, 1.5), (0.3, 8.3, 6.0)),), tasks)  # 1.7 m free at y = 5
    narrow = Scenario("narrow", tank, (Box((0.0, -0.5, 1.5), (0.3, 9.0, 6.0)),), tasks)  # 1.0 m: too narrow
    assert not reachable(closed) and reachable(gap) and not reachable(narrow)


# --- structures beside an endpoint (a training option; docs/scenarios.md) --------------------


@pytest.fixture(scope="module")
def beside():
    """(plain, with beside structures) of the first 30 train seeds, every endpoint offered one."""
    return [(generate(s), generate(s, beside_fraction=1.0)) for s in SUITES["train"].seeds[:30]]


def test_beside_structures_keep_every_other_obstacle_and_stand_0_6_to_0_8_m_from_an_endpoint(beside):
    assert scenario_to_toml(generate(1000, 0.0).scenario) == scenario_to_toml(generate(1000).scenario)
    placed = 0
    for plain, g in beside:
        s, n0 = g.scenario, len(plain.scenario.obstacles)
        assert s.obstacles[:n0] == plain.scenario.obstacles, s.name  # the suite's scenario, plus
        assert g.features[:len(plain.features)] == plain.features
        extra = g.features[len(plain.features):]
        assert all(f.role == "beside" for f in extra)
        placed += len(extra)
        assert s.name == plain.scenario.name and "beside=1" in s.source
        endpoints = [np.asarray(p) for t in s.tasks.values() for p in (t.start, t.target)]
        for ob in s.obstacles[n0:]:
            near = min(ob.signed_distance(q) for q in endpoints)
            assert BESIDE_CLEARANCE_M[0] - 1e-6 <= near < ENDPOINT_CLEARANCE_M, (s.name, ob, near)
        assert reachable(s), s.name
        sim = Simulator(s, SimConfig(nav_sensors=False))
        for t in s.tasks.values():
            sim.reset(t.start)
            ranges, _kind = sim.obs_ranges()
            assert float(ranges.min()) > COLLISION_RANGE_M, (s.name, t.start)
    # measured: 44 structures over these 30 seeds (of 60-120 endpoints): near many endpoints a
    # feature stands too close for another (BESIDE_GAP_M), or no sensor would keep 0.55 m from it
    assert placed >= 40


def test_beside_fraction_draws_from_its_own_stream_and_is_checked():
    kinds = {f.kind for s in SUITES["train"].seeds[:60] for f in generate(s, 1.0).features if f.role == "beside"}
    assert {"riser", "pipe_water", "pipe_air"} <= kinds, kinds  # under water and in air
    some = [generate(s, 0.3) for s in SUITES["train"].seeds[:30]]
    assert 0 < sum(any(f.role == "beside" for f in g.features) for g in some) < 30
    with pytest.raises(ValueError, match="beside_fraction"):
        generate(1000, 1.5)
