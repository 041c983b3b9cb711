"""`huauv eval`: the row JSON, parallel workers and Ray give the same seeded results, bad input."""

import json
import subprocess
import sys

import pytest

from huauv_stack.errors import UserError
from huauv_stack.learn.evaluation import run_row

FIELDS = {
    "scenario", "task", "policy", "trials", "successes", "collisions", "timeouts", "t_air_mean",
    "t_air_std", "t_water_mean", "t_water_std", "localization", "seed",
}


def test_eval_row_json_fields_and_parallel_parity():
    row, results = run_row("bba", "env1", "air-water", trials=3, seed=0, workers=1, progress=False)
    assert set(row) == FIELDS
    assert row["trials"] == 3 and row["successes"] + row["collisions"] + row["timeouts"] == 3
    assert row["successes"] == 3
    assert 20.0 < row["t_air_mean"] < 60.0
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
