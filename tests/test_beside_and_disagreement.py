"""benchmarks/beside_probe.py and benchmarks/teacher_disagreement.py on the real generator, env and
BBA: the paired scenarios differ only by the structures beside their endpoints; a teacher asked
about its own flight never disagrees, and a student that holds still is a stall the teacher
would leave."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from beside_probe import scenario_pairs  # noqa: E402
from teacher_disagreement import fly  # noqa: E402

from huauv_stack.companion import observation as ob  # noqa: E402
from huauv_stack.companion.bba import make_bba  # noqa: E402
from huauv_stack.learn.evaluation import trial_env  # noqa: E402
from sim.generator import generate_scenario  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402


def test_beside_pairs_are_the_suite_scenarios_plus_structures_near_their_endpoints(tmp_path):
    plain, beside, placed = scenario_pairs("validation", tmp_path, 4)
    assert len(plain) == len(beside) >= 1 and placed >= len(beside)
    for p, b in zip(plain, beside, strict=True):
        a, s = load_scenario(str(p)), load_scenario(str(b))
        seed = int(a.name.removeprefix("proc"))
        assert a.obstacles == generate_scenario(seed).obstacles  # the suite's own scenario
        assert s.obstacles[: len(a.obstacles)] == a.obstacles and len(s.obstacles) > len(a.obstacles)
        ends = [np.asarray(q) for t in s.tasks.values() for q in (t.start, t.target)]
        assert all(min(o.signed_distance(q) for q in ends) < 0.8 for o in s.obstacles[len(a.obstacles):])


class Hold:
    """A student that commands nothing: every step a stall."""

    def reset(self):
        pass

    def act(self, obs, context=None):
        return ob.unscale_command(ob.VelocityCommand(0.0, 0.0, 0.0)).astype(np.float32)


def test_a_teacher_never_stalls_against_itself_and_a_held_vehicle_is_a_stall():
    env = trial_env("env1", "air-water", "ekf")
    own = fly(make_bba("bba-glide-wide"), make_bba("bba-glide-wide"), env, 0)
    assert own["arrived"] and own["end"] == "arrived"
    held = fly(Hold(), make_bba("bba-glide-wide"), env, 0)
    assert not held["arrived"] and held["end"] == "time-out"
    assert held["stalled_steps"] == held["steps"] == ob.MAX_STEPS
    # env1's air start faces +x and its target lies 33.7 deg to the right (3.6, -2.4): held there,
    # the teacher would turn right at the full rate every step, never left, never switching side
    assert held["teacher_full_turn_steps"] == held["stalled_steps"]
    assert held["teacher_turn_left_share"] == 0.0 and held["teacher_side_changes"] == 0
    # the probe at the middle stalled step: the heading error there is the start's, -33.7 deg
    # (EKF noise aside), the teacher turns right at full rate, and a held student answers
    # nothing to any heading error
    assert abs(held["heading_err_rad"] - np.radians(-33.7)) < 0.1
    assert held["teacher_yaw_rad"] == -ob.MAX_YAW_STEP_RAD
    assert held["student_yaw_rad_at_heading_-0.3"] == held["student_yaw_rad_at_heading_+0.3"] == 0.0
    assert "probe_step" not in own  # a teacher flying itself never stalls
    sweep = np.array(held["heading_sweep"])
    assert np.all(sweep[:, 1] == 0.0)  # the held student, at every heading error
    assert np.all(sweep[sweep[:, 0] < -0.2, 2] == -ob.MAX_YAW_STEP_RAD)  # the teacher turns right toward the target


def test_list_misses_names_how_and_where_the_teacher_missed_beside_a_structure(tmp_path):
    """proc500001 with its beside structures: bba-glide-wide misses both tasks of trial 0 (measured:
    a sonar range under 0.5 m coming down 0.88 m from the air-to-water target, a sonar contact 15
    steps into the water-to-air climb)."""
    from beside_probe import list_misses

    _plain, beside, _placed = scenario_pairs("validation", tmp_path, 2)
    rows = list_misses("bba-glide-wide", [f for f in beside if f.stem == "proc500001"])
    assert [m["task"] for m in rows] == ["air-water", "water-air"]
    for m in rows:
        assert "sonar" in m["end"]
        assert 0.6 - 0.01 <= min(m["start_clearance_m"], m["target_clearance_m"]) < 0.8
        assert m["end_to_target_m"] > 0.5  # a miss ends outside the 0.5 m arrival sphere
