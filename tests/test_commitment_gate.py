"""benchmarks/commitment_gate.py: the committed tie_commitment.py and stall_count.py outputs join
on the policy path, in text or JSON; the rank correlation and the gate's count are the ones the
joined numbers give; a file without a table is refused by name."""

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from commitment_gate import main, read_arrivals, read_commitment  # noqa: E402

TIES1 = ROOT / "benchmarks/ties1_probe"
SEED0 = "benchmarks/ties1_probe/td3-lstm/seed_0/policies/episode_00150.npz"


def test_text_and_json_outputs_of_the_two_scripts_read_the_same():
    assert read_commitment(TIES1 / "tie_commitment_ahead_validation_seed1.txt") == pytest.approx(
        read_commitment(TIES1 / "tie_commitment_ahead_validation_seed1.json"), abs=5e-4)
    text = read_arrivals(TIES1 / "stall_env2_water-air.txt")
    assert text == read_arrivals(TIES1 / "stall_env2_water-air.json")
    assert text[SEED0] == (9, 30)  # the one-beam seed 0's hover (docs/agents.md)


def test_the_join_reports_the_hover_and_the_rank_correlation(tmp_path, capsys):
    paths = [f"run/seed_{k}/policy.npz" for k in range(4)]
    commit = tmp_path / "commit.json"
    means = dict(zip(paths, (0.2, 0.4, 0.6, 0.8), strict=True))
    commit.write_text(json.dumps({"policies": {p: {"mean": c} for p, c in means.items()}}))
    env2 = tmp_path / "env2.txt"
    env2.write_text("# env2\npolicy trials arrived stalled\n"
                    + "".join(f"{p} 30 {a} 0\n" for p, a in zip(paths, (30, 9, 30, 30), strict=True))
                    + "other.npz 30 1 0\n")
    assert main(["--commitment", str(commit), "--env2", str(env2)]) == 0
    out = capsys.readouterr().out
    assert "# 4 policies with both" in out  # other.npz has no commitment: left out
    # ranks of (0.2, 0.4, 0.6, 0.8) against shares (1, 0.3, 1, 1): rho = 0.258
    assert "rho (commitment, arrival share) = 0.258" in out
    assert "1 hover, commitments 0.400; a gate at their highest (0.400) would pass 2 policies and also stop 1" in out


def test_a_file_without_a_table_is_refused_by_name(tmp_path):
    bad = tmp_path / "notes.txt"
    bad.write_text("# nothing here\n")
    with pytest.raises(SystemExit, match="notes.txt: no table header"):
        read_arrivals(bad)
