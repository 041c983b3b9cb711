"""benchmarks/start_clearance.py: how near a task's start is to a structure, in the real env."""

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from start_clearance import start_reading  # noqa: E402


def test_env2_water_air_start_is_beside_the_underwater_pipe_which_its_sonar_does_not_see():
    """env2's water-to-air start (3.6, -2.4, -1.0) lies 0.5 m below the underwater pipe's axis
    (z = -0.5, radius 0.15 m, from (1.84, -3.87) to (4.28, -0.21)) and 0.648 m beside it: 0.669 m
    from its surface, nearer than the generator lets any start be (ENDPOINT_CLEARANCE_M = 0.8 m).
    The forward sonar's 20 ranges at reset all read more than 1 m."""
    from sim.generator import ENDPOINT_CLEARANCE_M

    ax, ay, bx, by = 1.84, -3.87, 4.28, -0.21
    px, py = 3.6, -2.4
    beside = abs((bx - ax) * (py - ay) - (by - ay) * (px - ax)) / math.hypot(bx - ax, by - ay)
    nearest_m, closest_range_m = start_reading("env2", "water-air")
    assert nearest_m == pytest.approx(math.hypot(beside, 0.5) - 0.15, abs=1e-3)
    assert nearest_m < ENDPOINT_CLEARANCE_M
    assert closest_range_m > 1.0
