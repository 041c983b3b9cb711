"""benchmarks/mission_time_budget.py: its lower bound on a mission's time is a bound, checked
against geometry worked by hand (issue 16's env1 air-water time target)."""

import importlib.util
import math
from pathlib import Path

import numpy as np

from sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("mission_time_budget", ROOT / "benchmarks" / "mission_time_budget.py")
budget = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(budget)


def test_open_grid_paths_lie_between_the_segment_and_its_grid_stretch():
    free = np.ones((81, 81), bool)
    dist = budget.path_lengths(free, 0.1, (0, 0))
    for i, j in [(80, 0), (80, 80), (80, 40), (80, 17), (33, 80)]:
        seg = 0.1 * math.hypot(i, j)
        assert seg - 1e-9 <= dist[i, j] <= seg * budget.GRID_STRETCH + 1e-9


def test_time_bound_ends_on_the_arrival_sphere():
    # level flight: the horizontal path less the arrival radius at full forward speed
    assert budget.time_bound(4.0, 0.0, 0.25, 0.25, 0.5)[0] == 14.0
    # straight down: the same along z
    assert abs(budget.time_bound(0.0, -3.0, 0.25, 0.25, 0.5)[0] - 10.0) < 1e-9
    # both: never below either axis alone, shortened by at most the arrival radius
    t, _ = budget.time_bound(4.0, -4.0, 0.25, 0.25, 0.5)
    assert (4.0 - 0.5) / 0.25 <= t <= 4.0 / 0.25


def test_env1_path_goes_round_the_column_inflated_by_the_collision_range():
    # env1 air-water: from (0, 0) to (3.6, -2.4) past the column at (2, -2), radius 0.6 m; ranges
    # >= 0.5 m keep the centre 1.1 m from its axis. The tangent-arc-tangent path, by hand:
    c, r = np.array([2.0, -2.0]), 0.6 + 0.5
    a, b = np.array([0.0, 0.0]) - c, np.array([3.6, -2.4]) - c
    la, lb = np.linalg.norm(a), np.linalg.norm(b)
    arc = math.acos(a @ b / (la * lb)) - math.acos(r / la) - math.acos(r / lb)
    by_hand = math.sqrt(la**2 - r**2) + math.sqrt(lb**2 - r**2) + r * arc  # 4.49 m
    s = load_scenario("env1")
    xs, ys, free = budget.free_grid(s, -1.0, 2.5, 0.05, 0.5)
    cell = (int(np.argmin(np.abs(xs - 0.0))), int(np.argmin(np.abs(ys - 0.0))))
    dist = budget.path_lengths(free, 0.05, cell)
    grid = dist[int(np.argmin(np.abs(xs - 3.6))), int(np.argmin(np.abs(ys + 2.4)))]
    assert 4.4 < by_hand < 4.6
    assert by_hand - 0.05 <= grid <= by_hand * budget.GRID_STRETCH + 0.05
    assert grid / budget.GRID_STRETCH <= by_hand + 0.05  # the bound's path stays below the true one


def test_flight_split_counts_stalls_and_the_vertical_end():
    # 10 steps at 0.25 m/s, 3 stopped, 5 more at 0.25 m/s, then 4 straight down (0.2 s steps)
    xs = np.concatenate([np.arange(11) * 0.05, np.full(3, 0.5), 0.5 + np.arange(1, 6) * 0.05, np.full(4, 0.75)])
    zs = np.concatenate([np.full(19, 1.0), 1.0 - np.arange(1, 5) * 0.05])
    traj = np.stack([xs, np.zeros_like(xs), zs], axis=1)
    s = budget.flight_split(traj, 0.75, 0.2, 0.25)
    assert abs(s["time_s"] - 22 * 0.2) < 1e-9 and abs(s["horizontal_m"] - 0.75) < 1e-9
    assert abs(s["stalled_s"] - 3 * 0.2) < 1e-9 and abs(s["vertical_end_s"] - 4 * 0.2) < 1e-9
    assert abs(s["detour_s"]) < 1e-9 and abs(s["slow_s"] - (22 * 0.2 - 0.75 / 0.25)) < 1e-9
    assert abs(s["first_descent_s"] - 21 * 0.2) < 1e-9  # more than 0.1 m below the start: the third down step
