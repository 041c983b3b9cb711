"""benchmarks/table2.py --method paper: the paper's method's Env1 rows are the committed Table I
env2 rows of the bundled -paper policies (one file for both tables), and a Both or Env2 policy not
trained yet is a row marked as such, not an error or a made-up row."""

import dataclasses
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import table2  # noqa: E402


def test_the_env1_rows_of_the_paper_method_are_table_i_env2_rows_of_the_bundled_policies():
    for algo in ("td3-lstm", "sac-lstm"):
        for task in ("air-water", "water-air"):
            f = table2.row_file(task, algo, "Env1", "paper")
            assert f == ROOT / "docs/results_paper/ekf" / f"env2_{task}_{algo}-paper.json"
            r = json.loads(f.read_text())
            assert (r["policy"], r["scenario"], r["task"], r["trials"]) == (f"bundled:{algo}-paper", "env2", task, 100)


def test_an_untrained_row_is_reported_as_missing(monkeypatch):
    missing = "benchmarks/table2/{algo}-not-trained/policy.npz"
    monkeypatch.setitem(table2.METHODS, "paper", dataclasses.replace(
        table2.METHODS["paper"], policies={**table2.TRAINED_PAPER, "Env2": missing}, cache=ROOT / "out" / "not-made"))
    r, shown = table2.row("air-water", "sac-lstm", "Env2", 100, 1, False, method="paper")
    assert r is None and "sac-lstm-not-trained/policy.npz --scenario env2 --task air-water" in shown
    assert not (ROOT / "out" / "not-made").exists()  # nothing flown, nothing written
    # the students' table keeps its own files
    assert table2.row_file("air-water", "sac-lstm", "Env2", "students") == table2.OUT / "air-water_sac-lstm_Env2.json"


def test_a_rows_misses_are_listed_by_what_ended_them():
    r = {"trials": 100, "successes": 44, "misses": {"contact (sonar), moving forward": 50, "time-out": 6}}
    assert table2.misses_line("A-W", "sac-lstm", "Both", r) == (
        "| A-W sac-lstm | Both | 56 | 50 contact (sonar), moving forward; 6 time-out |")
    # a row cached before the field, or one with no misses, says so
    assert table2.misses_line("W-A", "td3-lstm", "Env1", {"trials": 100, "successes": 100}).endswith("| 0 | none |")
