"""benchmarks/teacher_noise.py: with no noise it flies the evaluation's own trials, and its
noisy trials are reproducible and really perturbed (the proxy for a teacher's students)."""

import importlib.util
from pathlib import Path

import pytest

from huauv_stack.companion.bba import BBA_VARIANTS
from huauv_stack.learn.evaluation import run_trial, trial_env, write_suite_scenarios

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("teacher_noise", ROOT / "benchmarks" / "teacher_noise.py")
teacher_noise = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(teacher_noise)


@pytest.fixture(scope="module")
def first_validation_scenario(tmp_path_factory):
    return str(write_suite_scenarios("validation", tmp_path_factory.mktemp("validation"), count=1)[0])


@pytest.mark.parametrize("task", ["air-water", "water-air"])
def test_without_noise_a_trial_is_the_evaluations(first_validation_scenario, task):
    late = BBA_VARIANTS["bba-glide-late"]
    ok, end = teacher_noise.noisy_trial((late, first_validation_scenario, task, 1, 0.0))
    ref = run_trial("bba-glide-late", first_validation_scenario, task, 1, "ekf")
    assert (ok, end) == (ref.success, ref.end)


def test_noisy_trials_repeat_and_differ_from_the_clean_one(first_validation_scenario):
    late = BBA_VARIANTS["bba-glide-late"]
    job = (late, first_validation_scenario, "air-water", 0, 0.3)
    a, b = teacher_noise.noisy_trial(job), teacher_noise.noisy_trial(job)
    assert a == b
    env = trial_env(first_validation_scenario, "air-water", "ekf")  # the env the trials flew
    noisy_steps = env.steps
    teacher_noise.noisy_trial((late, first_validation_scenario, "air-water", 0, 0.0))
    assert env.steps != noisy_steps  # the noise changed the flight (its length, at least)
