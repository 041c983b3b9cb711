"""benchmarks/recipe_scores.py on the selection files the probes checked in: it gives back the
figures docs/agents.md decided by, sums evaluation seeds per run, and names what is wrong."""

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import recipe_scores  # noqa: E402

BUNDLED = ROOT / "benchmarks/wide_teacher_probe/selection_3trials_td3-lstm.json"
SQUEEZE = ROOT / "benchmarks/squeeze_probe/selection_3trials_td3-lstm.json"


def test_the_squeeze_probe_rule_reads_as_docs_agents_md_decided_it(capsys):
    recipe_scores.main(["--recipe", f"bundled={BUNDLED}", "--recipe", f"squeeze={SQUEEZE}", "--baseline", "bundled"])
    out = capsys.readouterr().out
    assert "221.0 +- 1.7" in out and "215.7 +- 8.1" in out
    assert "squeeze: mean 215.7 against bundled's 221.0 (-5.3): below the baseline" in out


def test_a_run_scores_the_sum_over_its_evaluation_seeds(tmp_path):
    data = json.loads(BUNDLED.read_text())
    other = {**data, "seed": 2, "results": [{**r, "successes": r["successes"] - 10} for r in data["results"]]}
    (tmp_path / "s2.json").write_text(json.dumps(other))
    seeds, runs = recipe_scores.recipe_table([BUNDLED, tmp_path / "s2.json"])
    assert seeds == [1, 2]
    assert runs["benchmarks/wide_teacher_probe/td3-lstm/seed_0"] == [222, 212]


def test_files_of_one_recipe_must_hold_the_same_runs_at_different_seeds(tmp_path):
    with pytest.raises(SystemExit, match="evaluation seed 1 twice"):
        recipe_scores.recipe_table([BUNDLED, BUNDLED])
    data = json.loads(BUNDLED.read_text())
    (tmp_path / "fewer.json").write_text(json.dumps({**data, "seed": 2, "results": data["results"][:2]}))
    with pytest.raises(SystemExit, match="differ from"):
        recipe_scores.recipe_table([BUNDLED, tmp_path / "fewer.json"])
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(SystemExit, match="not a select_checkpoint.py --json file"):
        recipe_scores.recipe_table([tmp_path / "bad.json"])


def test_a_bad_recipe_or_baseline_is_a_one_line_error(capsys):
    with pytest.raises(SystemExit):
        recipe_scores.main(["--recipe", "bundled"])
    assert "'bundled' is not NAME=JSON" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        recipe_scores.main(["--recipe", f"a={BUNDLED}", "--baseline", "b"])
    assert "--baseline 'b' is none of the recipes (a)" in capsys.readouterr().err


def test_the_plot_is_drawn_beside_the_table(tmp_path, capsys):
    png = tmp_path / "scores.png"
    recipe_scores.main(["--recipe", f"bundled={BUNDLED}", "--recipe", f"squeeze={SQUEEZE}", "--baseline", "bundled",
                        "--plot", str(png), "--title", "td3-lstm"])
    assert f"wrote {png}" in capsys.readouterr().out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000


def test_misses_are_the_mean_per_snapshot_of_the_jsons_that_record_them(tmp_path, capsys):
    data = json.loads(BUNDLED.read_text())
    rows = [{**r, "misses": {"time-out": 2 * i, "contact (lidar), moving forward": 3},
             "closest_range_median_m": 0.6 + i / 10, "near_pass_arrivals": 10 * i}
            for i, r in enumerate(data["results"])]
    (tmp_path / "s2.json").write_text(json.dumps({**data, "seed": 2, "results": rows}))
    n, by_reason, closest, near = recipe_scores.recipe_margins([BUNDLED, tmp_path / "s2.json"])
    assert n == 3 and by_reason == {"contact (lidar), moving forward": 3.0, "time-out": 2.0}
    assert closest == pytest.approx(0.7) and near == pytest.approx(10.0)
    assert recipe_scores.recipe_margins([BUNDLED]) is None
    (tmp_path / "b2.json").write_text(json.dumps({**json.loads(SQUEEZE.read_text()), "seed": 2}))
    recipe_scores.main(["--recipe", f"a={tmp_path / 's2.json'}", "--recipe", f"b={tmp_path / 'b2.json'}", "--misses"])
    out = capsys.readouterr().out
    assert "b: no JSON records misses" in out and "time-out" in out
