"""benchmarks/teacher_share.py: the teacher flown as the supervised policy, with the real
supervisor and its fallback, in the real env."""

import importlib.util
from pathlib import Path

from huauv_stack.companion.bba import BBA_VARIANTS

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("teacher_share", ROOT / "benchmarks" / "teacher_share.py")
teacher_share = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(teacher_share)


def test_noise_free_teacher_in_env1_is_never_handed_over():
    """With noise-free ranges bba-glide-late never closes on env1's column fast enough for the
    time to collision: it flies every step itself and arrives."""
    r = teacher_share.supervised_trial((BBA_VARIANTS["bba-glide-late"], "env1", "air-water", 0, False, ()))
    assert r["arrived"] and not r["collided"]
    assert r["primary_steps"] == r["steps"] and r["handover_reasons"] == []


def test_a_supervisor_that_hands_over_at_any_range_takes_the_whole_flight():
    """collision_floor_m at its maximum (5 m, more than any range in env1's tank from the start)
    hands over on the first step and never back: the primary flies none of it."""
    r = teacher_share.supervised_trial((BBA_VARIANTS["bba-glide-late"], "env1", "air-water", 0, False,
                                        ("collision_floor_m=5", "collision_range_m=5", "collision_clear_m=10")))
    assert r["primary_steps"] == 0
    assert r["handover_reasons"] and r["handover_reasons"][0].startswith("collision_imminent")
    rows = [teacher_share.summarize("bba-glide-late", "env1", "air-water", False, [r])]
    assert rows[0]["share_mean"] == 0.0 and rows[0]["arrived_primary_90"] == 0
    assert "| bba-glide-late | env1 | air-water | off |" in teacher_share.format_table(rows)
