"""`huauv eval --suite`: a suite slice for both tasks, the per-scenario rows, the totals at the top
level (as a row's), the BBA rows beside, the plot; the rows are the single rows of run_row."""

import json
import subprocess
import sys

import pytest

from huauv_stack.errors import UserError
from huauv_stack.learn.evaluation import run_row, run_suite, write_suite_scenarios


def test_suite_slice_rows_are_the_single_rows(tmp_path):
    files = write_suite_scenarios("validation", tmp_path / "val", count=2)
    assert [f.name for f in files] == ["proc500000.toml", "proc500001.toml"]
    mtime = files[0].stat().st_mtime_ns
    assert write_suite_scenarios("validation", tmp_path / "val", count=2) == files
    assert files[0].stat().st_mtime_ns == mtime  # the same text is not rewritten
    res = run_suite("bba", "validation", files, trials_per_scenario=1, seed=0, progress=False)
    assert (res["trials"], res["scenarios"], len(res["rows"])) == (4, 2, 4)
    assert res["successes"] == sum(r["successes"] for r in res["rows"])
    assert res["successes"] + res["collisions"] + res["timeouts"] == 4
    # every miss is counted once by its end reason, in the row and in the suite's total
    assert sum(res["misses"].values()) == 4 - res["successes"]
    assert all(sum(r["misses"].values()) == r["trials"] - r["successes"] for r in res["rows"])
    assert sum(v["trials"] for v in res["by_task"].values()) == 4
    # the margin kept: arrivals closer than the supervisor's floor add up, and the suite's median
    # of the trials' closest ranges lies among the rows' (one trial a row: their own closest range)
    assert res["near_pass_arrivals"] == sum(r["near_pass_arrivals"] for r in res["rows"])
    medians = [r["closest_range_median_m"] for r in res["rows"]]
    assert min(medians) <= res["closest_range_median_m"] <= max(medians) and min(medians) > 0.0
    for r in res["rows"]:  # each row is the row `huauv eval --scenario FILE --task T --trials 1` gives
        single, _ = run_row("bba", r["scenario"], r["task"], trials=1, seed=0, progress=False)
        assert {k: r[k] for k in single if k != "commit_modified"} == {
            k: v for k, v in single.items() if k != "commit_modified"}
        assert r["scenario_name"] == f"proc{r['suite_seed']}"
    with pytest.raises(UserError, match="trials-per-scenario"):
        run_suite("bba", "validation", files, trials_per_scenario=0)
    with pytest.raises(UserError, match="--suite"):
        write_suite_scenarios("env2", tmp_path / "x")


def test_cli_suite_json_breakdown_and_plot(tmp_path):
    out, png = tmp_path / "suite.json", tmp_path / "suite.png"
    r = subprocess.run(
        [sys.executable, "-m", "huauv_stack.cli", "eval", "--suite", "test", "--scenarios", "2", "--policy",
         "bba-glide", "--policies", "bba,bba-glide", "--json", str(out), "--plot", str(png)],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    d = json.loads(out.read_text())
    assert d["suite"] == "test" and d["policy"] == "bba-glide" and d["trials"] == 4
    assert 0 <= d["successes"] <= d["trials"] and len(d["rows"]) == 4
    assert [b["policy"] for b in d["beside"]] == ["bba"]  # --policy first, duplicates dropped
    assert "proc900000" in r.stdout and "proc900001" in r.stdout and "TOTAL" in r.stdout
    assert f"{d['closest_range_median_m']:.2f} m" in r.stdout  # the margin line under the totals
    assert f"{d['successes']}/4" in r.stdout
    assert png.stat().st_size > 10_000
    only = subprocess.run(
        [sys.executable, "-m", "huauv_stack.cli", "eval", "--suite", "train", "--scenarios", "1", "--task",
         "water-air", "--policy", "bba", "--json", str(out), "--plot", str(png)],
        capture_output=True, text=True, timeout=300,
    )
    assert only.returncode == 0, only.stderr[-2000:]
    d = json.loads(out.read_text())
    assert d["tasks"] == ["water-air"] and d["trials"] == 1 and d["beside"] == []
    assert d["suite"] == "train" and d["rows"][0]["scenario_name"] == "proc1000"  # the train suite's first seed


@pytest.mark.parametrize("args, words", [
    (["--suite", "test", "--scenario", "env1"], "leave out --table, --scenario and --trials"),
    (["--suite", "test", "--trials", "5"], "--trials-per-scenario"),
    (["--suite", "test", "--scenarios", "0"], "--scenarios must be >= 1"),
    (["--scenarios", "2"], "go with --suite"),
])
def test_cli_suite_bad_input_is_one_line(args, words):
    r = subprocess.run([sys.executable, "-m", "huauv_stack.cli", "eval", *args], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and words in lines[0], r.stderr
