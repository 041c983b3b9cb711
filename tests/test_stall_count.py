"""benchmarks/stall_count.py on the real env and policies: the hover docs/agents.md traces (the
swift probe's td3-lstm seed 0 in front of env2's half wall, "A teacher without the crawl") is one
long run of stalled steps; its teacher, flying the same trial, never stalls. And
blocked_near_target.py's geometry on the paper's scenarios."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from stall_count import longest_run, stall_trial, summarize  # noqa: E402

SEED0 = str(ROOT / "benchmarks/swift_probe/td3-lstm/seed_0/policies/episode_00150.npz")


def test_longest_run_counts_consecutive_stalls_only():
    assert longest_run([]) == 0
    assert longest_run([True, True, False, True, True, True, False]) == 3


def test_the_hovering_student_stalls_for_most_of_its_trial_and_its_teacher_not_at_all():
    # trial 2 of the Table I row (evaluation seed 0): a time-out in teacher_disagreement.py's table
    student = stall_trial((SEED0, "env2", "water-air", 2))
    assert not student["arrived"] and student["end"] == "time-out"
    assert student["longest_stall_steps"] >= 300  # 30 s of 50: the fixed point, not a pause
    teacher = stall_trial(("bba-glide-swift", "env2", "water-air", 2))
    assert teacher["arrived"] and teacher["stalled_steps"] == 0
    s = summarize([student, teacher], min_run=20)
    assert (s["trials"], s["arrived"], s["long_stall_trials"], s["long_stall_arrived"]) == (2, 1, 1, 0)


def test_blocked_near_target_finds_env2s_half_wall_and_not_env1s_riser():
    from blocked_near_target import blocked_before_target_m

    from sim.scenario import load_scenario

    env2, env1 = load_scenario("env2"), load_scenario("env1")
    # the half wall's 0.2 m thickness 30 % of the 4.33 m way before the target (sim/scenarios/env2.toml)
    assert 1.25 < blocked_before_target_m(env2, "water-air", 2.0) < 1.45
    assert blocked_before_target_m(env2, "water-air", 1.2) is None
    assert blocked_before_target_m(env1, "water-air", 2.0) is None  # its riser stands 2.8 m out
    assert blocked_before_target_m(env2, "air-water", 2.0) is None  # the target is under water
