"""benchmarks/supervisor_share.py: a suite's rows pool into one per task with the counts summed
and the share weighted by trials, and the table puts each rule's cell in its column."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("supervisor_share", ROOT / "benchmarks" / "supervisor_share.py")
share = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(share)


def _row(scenario, trials, successes, collisions, mean, low, at90, misses):
    return {"policy": "bundled:sac-lstm", "scenario": scenario, "task": "air-water", "trials": trials,
            "successes": successes, "collisions": collisions, "timeouts": trials - successes - collisions,
            "policy_share_mean": mean, "policy_share_min": low, "arrived_policy_90": at90, "misses": misses}


def test_pooled_rows_sum_counts_and_weight_the_share_by_trials():
    a = _row("a.toml", 3, 3, 0, 0.9, 0.8, 2, {})
    b = _row("b.toml", 1, 0, 1, 0.5, 0.5, 0, {"contact (sonar), moving forward, policy flying": 1})
    p = share.pooled([a, b], "validation")
    assert (p["scenario"], p["trials"], p["successes"], p["collisions"], p["arrived_policy_90"]) == \
        ("validation", 4, 3, 1, 2)
    assert p["policy_share_mean"] == (3 * 0.9 + 1 * 0.5) / 4 and p["policy_share_min"] == 0.5
    assert p["misses"] == {"contact (sonar), moving forward, policy flying": 1}
    assert p["scenarios"] == ["a.toml", "b.toml"]
    rules = list(share.RULES)
    lines = share.table([{**p, "rule": rules[1]}, {**p, "rule": rules[3]}])
    cell = "3/4, 1, 80 % (50 %), 2"
    assert lines[-1] == f"| sac-lstm | validation | air-water | - | {cell} | - | {cell} | - | - |"


def test_each_saved_row_flew_the_parameters_its_column_now_names():
    """The rules are overrides of today's defaults; session 12's rows, flown when the one-step
    speed was the default, are put in the column whose overrides give the parameters they flew."""
    import json

    from huauv_stack.companion.supervisor import SupervisorParams

    for name in ("share_100.json", "share_validation_3.json"):
        rows = json.loads((ROOT / "benchmarks" / "supervisor" / name).read_text())
        for r in rows:
            rule = share.OLD_NAMES.get(r["rule"], r["rule"])
            want = SupervisorParams().with_overrides(list(share.RULES[rule]))
            assert SupervisorParams(**r["supervisor"]) == want, (name, r["rule"])
        assert len(share.table(rows)) == 2 + len({(r["policy"], r["scenario"], r["task"]) for r in rows})


def test_policies_are_bundled_names_or_specs():
    assert share.policy_spec("sac-lstm") == "bundled:sac-lstm"
    for spec in ("bundled:td3-lstm", "runs/x/seed_2/policies/episode_00125.npz", "policy.npz"):
        assert share.policy_spec(spec) == spec


def test_a_bad_rules_column_is_refused_by_name(capsys):
    import pytest

    for bad in ("7", "0", "x", "1,,2"):
        with pytest.raises(SystemExit) as exit_info:
            share.main(["--rules", bad])
        assert exit_info.value.code == 2 and f"--rules {bad!r}" in capsys.readouterr().err
