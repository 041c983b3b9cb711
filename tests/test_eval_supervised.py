"""`huauv eval --supervised`: the learned policy flies under the real supervisor in the fast env,
as `huauv fly` flies it, and the row says who flew. A supervisor that never fires changes
nothing about the flight; the default one hands over and counts it."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from huauv_stack.companion.supervisor import SupervisorParams
from huauv_stack.learn.evaluation import key_mismatch, row_key, run_row

POLICY = "bundled:sac-lstm"
# a student of bba-glide-late (bundled until session 14, kept for Table II): it closes on env2's
# walls to under the supervisor's 0.6 m floor, where the bundled student of bba-glide-wide rarely does
CLOSES_ON_WALLS = str(Path(__file__).resolve().parents[1] / "benchmarks" / "table2" / "sac-lstm-env1" / "policy.npz")
# every check out of reach: collision only at the task's own 0.5 m, the loosest deadline
SILENT = ("collision_floor_m=0.5", "collision_range_m=0.5", "collision_ttc_s=0", "policy_deadline_s=0.2",
          "max_position_sigma_m=10")


def test_a_supervisor_that_never_fires_flies_the_policy_exactly():
    raw_row, raw = run_row(POLICY, "env1", "water-air", trials=1, localization="ekf", progress=False)
    row, sup = run_row(POLICY, "env1", "water-air", trials=1, localization="ekf", progress=False,
                       supervisor=SILENT)
    assert np.array_equal(sup[0].trajectory_m, raw[0].trajectory_m)
    assert sup[0].policy_steps == sup[0].steps and sup[0].handovers == 0
    assert row["policy_share_mean"] == 1.0 and row["handovers_mean"] == 0.0
    assert row["arrived_policy_90"] == row["successes"] == raw_row["successes"] == 1
    assert row["supervisor"]["collision_floor_m"] == 0.5 and "supervisor" not in raw_row


def test_default_supervisor_row_counts_the_hand_overs():
    row, results = run_row(CLOSES_ON_WALLS, "env2", "air-water", trials=2, localization="ekf", progress=False,
                           supervisor=())
    assert row["supervisor"] == asdict(SupervisorParams())
    shares = [r.policy_steps / r.steps for r in results]
    assert row["policy_share_mean"] == pytest.approx(np.mean(shares), abs=1e-4)
    assert row["policy_share_min"] == pytest.approx(min(shares), abs=1e-4)
    # the policy flies every step of a trial without a hand-over, and only then
    assert all((r.policy_steps == r.steps) == (r.handovers == 0) for r in results)
    # this student closes on env2's walls to under the 0.6 m floor (docs/supervisor.md): in 2 trials
    # the supervisor takes over at least once. (In env1 the default, since it fits the closing
    # speed over 2 s, may give a trial no hand-over at all.)
    assert sum(r.handovers for r in results) >= 1
    assert row["handovers_mean"] == np.mean([r.handovers for r in results])


def test_supervised_key_differs_from_the_unsupervised_one():
    plain = row_key(POLICY, "env1", "air-water", 1, 0, "ekf")
    supervised = row_key(POLICY, "env1", "air-water", 1, 0, "ekf", ())
    assert key_mismatch(plain, plain) == []
    assert [d.split(":")[0] for d in key_mismatch(plain, supervised)] == ["supervisor"]
    other = row_key(POLICY, "env1", "air-water", 1, 0, "ekf", ("recover_s=1",))
    assert [d.split(":")[0] for d in key_mismatch(supervised, other)] == ["supervisor"]


@pytest.mark.parametrize("argv,message", [
    (["--policy", "bba", "--supervised"], "bba is a BBA; the supervisor supervises a learned policy"),
    (["--policy", POLICY, "--supervisor-param", "recover_s=1"], "--supervisor-param goes with --supervised"),
    (["--policy", POLICY, "--supervised", "--supervisor-param", "nope=1"], "nope"),
    (["--policy", POLICY, "--supervised", "--suite", "validation"], "--supervised is for one row"),
])
def test_cli_bad_supervised_requests(argv, message):
    r = subprocess.run([sys.executable, "-m", "huauv_stack.cli", "eval", "--trials", "1", *argv],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr and message in r.stderr, r.stderr


def test_cli_supervised_prints_who_flew(tmp_path):
    out = tmp_path / "row.json"
    r = subprocess.run([sys.executable, "-m", "huauv_stack.cli", "eval", "--policy", POLICY, "--scenario", "env1",
                        "--task", "water-air", "--trials", "1", "--supervised", "--json", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    row = json.loads(out.read_text())
    assert f"the learned policy flew {100 * row['policy_share_mean']:.1f} % of the steps" in r.stdout
