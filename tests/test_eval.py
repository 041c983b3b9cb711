"""`huauv eval`: the row JSON, parallel workers and Ray give the same seeded results, bad input."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from huauv_stack.errors import UserError
from huauv_stack.learn.evaluation import run_row

FIELDS = {
    "scenario", "task", "policy", "trials", "successes", "collisions", "timeouts", "t_air_mean",
    "t_air_std", "t_water_mean", "t_water_std", "localization", "seed",
    "commit", "commit_modified", "policy_sha256", "scenario_sha256",  # what made the row (issue 15)
    "misses",  # the missed trials by end reason (docs/design.md, "Evaluation row JSON")
    "closest_range_median_m", "near_pass_arrivals",  # the margin the trials kept (session 19)
}


def test_eval_row_json_fields_and_parallel_parity():
    row, results = run_row("bba", "env1", "air-water", trials=3, seed=0, workers=1, progress=False)
    assert set(row) == FIELDS
    assert row["trials"] == 3 and row["successes"] + row["collisions"] + row["timeouts"] == 3
    assert row["successes"] == 3
    assert 20.0 < row["t_air_mean"] < 60.0
    # the paper's BBA arrives without a collision, so no trial came inside the 0.5 m collision range
    assert 0.5 < row["closest_range_median_m"] < 10.0 and 0 <= row["near_pass_arrivals"] <= 3
    row2, _ = run_row("bba", "env1", "air-water", trials=3, seed=0, workers=2, progress=False)
    assert row2 == row  # per-trial seeds, so processes change nothing


def test_eval_with_local_ray_matches_in_process():
    pytest.importorskip("ray")
    row, _ = run_row("bba", "env1", "water-air", trials=2, seed=1, progress=False)
    row_ray, _ = run_row("bba", "env1", "water-air", trials=2, seed=1, progress=False, ray_address="local")
    import ray

    ray.shutdown()
    assert row_ray == row


def test_bad_policy_and_trials():
    with pytest.raises(UserError, match="no bundled policy"):
        run_row("bundled:nope", "env1", "air-water", trials=1)
    with pytest.raises(UserError, match="trials"):
        run_row("bba", "env1", "air-water", trials=0)


def test_cli_writes_json(tmp_path):
    out = tmp_path / "row.json"
    r = subprocess.run(
        [sys.executable, "-m", "huauv_stack.cli", "eval", "--policy", "bba", "--trials", "1", "--json", str(out),
         "--plot", str(tmp_path / "row.png")],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr
    row = json.loads(out.read_text())
    assert set(row) == FIELDS and row["successes"] == 1
    assert (tmp_path / "row.png").stat().st_size > 10_000
    bad = subprocess.run(
        [sys.executable, "-m", "huauv_stack.cli", "eval", "--policy", "nope.pt"], capture_output=True, text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "nope.pt" in bad.stderr


def test_row_carries_commit_and_policy_hash():
    import hashlib

    from huauv_stack.companion.loader import BUNDLED_DIR
    from huauv_stack.learn.agents.common import git_commit

    before = git_commit()["git_commit"]
    row, _ = run_row("bundled:sac-lstm", "env1", "water-air", trials=1, seed=3, localization="ekf", progress=False)
    want = hashlib.sha256((BUNDLED_DIR / "sac-lstm" / "policy.npz").read_bytes()).hexdigest()
    assert row["policy_sha256"] == want and len(want) == 64
    assert row["commit"] in (before, git_commit()["git_commit"]) and len(row["commit"]) == 40  # others commit too
    assert (row["trials"], row["seed"], row["localization"]) == (1, 3, "ekf")
    scen = Path(__file__).resolve().parents[1] / "sim" / "scenarios" / "env1.toml"
    assert row["scenario_sha256"] == hashlib.sha256(scen.read_bytes()).hexdigest()
    bba, _ = run_row("bba", "env1", "water-air", trials=1, progress=False)
    assert bba["policy_sha256"] is None  # the BBA is code: the commit names it


def test_table_recomputes_a_row_whose_key_differs(tmp_path):
    """--trials 1 then --trials 2 into one folder: the second run recomputes every row and says
    why; a third identical run reuses them; a row made at another commit is recomputed unless
    --any-commit."""
    def table(*extra):
        r = subprocess.run([sys.executable, "-m", "huauv_stack.cli", "eval", "--table", "--policies", "bba",
                            "--results-dir", str(tmp_path), *extra], capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-2000:]
        return r.stdout

    table("--trials", "1")
    out = table("--trials", "2")
    assert out.count("recomputing, the cached row's key differs: trials: 1 -> 2") == 4, out
    rows = [json.loads(f.read_text()) for f in sorted((tmp_path / "truth").glob("*.json"))]
    assert len(rows) == 4 and all(r["trials"] == 2 for r in rows)
    assert "/2" in out and "/1 " not in out  # the table shows successes out of the row's trials
    from huauv_stack.learn.agents.common import git_commit

    before = git_commit()["git_commit"]
    out = table("--trials", "2")
    if git_commit()["git_commit"] == before == rows[0]["commit"]:  # (in a shared tree others may commit meanwhile)
        assert out.count(": cached ") == 4 and "recomputing" not in out
    f = tmp_path / "truth" / "env1_air-water_bba.json"
    row = json.loads(f.read_text())
    f.write_text(json.dumps({**row, "commit": "0" * 40}))
    out = table("--trials", "2", "--any-commit")
    assert out.count(": cached ") == 4 and "made by commit 000000000000; --any-commit" in out
    out = table("--trials", "2")
    assert "env1 air-water bba: recomputing, the cached row's key differs: commit: 000000000000 ->" in out


def test_end_reason_names_the_rule_the_sensor_and_the_manoeuvre():
    from huauv_stack.companion.observation import VelocityCommand
    from huauv_stack.learn.evaluation import end_reason

    turn = VelocityCommand(forward_mps=0.0, vertical_mps=0.0, yaw_change_rad=0.25)
    ahead = VelocityCommand(forward_mps=0.25, vertical_mps=-0.05, yaw_change_rad=0.0)
    hit = {"arrived": False, "collided": True, "collision_cause": "range<0.5m", "range_sensor": "sonar"}
    assert end_reason(hit, False, turn, 0.53) == "range<0.5m (sonar), turning in place"
    blind = {**hit, "collision_cause": "contact", "range_sensor": "lidar"}
    assert end_reason(blind, False, ahead, 3.3) == "contact (lidar), moving forward, outside the ring's plane"
    assert end_reason(blind, False, ahead, 0.6) == "contact (lidar), moving forward"
    assert end_reason({"arrived": False, "collided": False}, True, ahead, 5.0) == "time-out"
    assert end_reason({"arrived": True, "collided": False}, False, ahead, 5.0) == "arrived"


def test_the_cli_table_default_names_the_evaluation_table_policies():
    """`huauv eval --table`'s default rows (kept in the light CLI module, which does not import
    the evaluation) are evaluation.TABLE_POLICIES, the BBA variants among them but the probes'."""
    from huauv_stack.commands import eval as eval_cmd
    from huauv_stack.companion.bba import PROBE_VARIANTS
    from huauv_stack.companion.loader import BBA_SPECS
    from huauv_stack.learn import evaluation

    assert eval_cmd.TABLE_POLICIES.split(",") == list(evaluation.TABLE_POLICIES)
    assert set(BBA_SPECS) - set(PROBE_VARIANTS) <= set(evaluation.TABLE_POLICIES)
