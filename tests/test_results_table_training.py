"""benchmarks/results_table.py --training-only: the training section of a results page is remade
from the bundled runs' files, one row per bundled run, and the rest of the page is kept line for
line; a page without the section is refused by name."""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import results_table  # noqa: E402


def test_the_training_section_is_replaced_and_nothing_else_changes(tmp_path, monkeypatch):
    monkeypatch.setattr(results_table, "PLOTS", tmp_path)  # the tracked plot stays as it is
    page = tmp_path / "results.md"
    before = ["# Results", "intro", "", results_table.TRAINING_HEADING, "", "| stale | row |", "",
              "## Localization: ekf", "", "rows"]
    page.write_text("\n".join(before) + "\n")
    assert results_table.replace_training_section(page) == 0
    after = page.read_text().splitlines()
    assert after[:3] == before[:3] and after[after.index("## Localization: ekf"):] == before[7:]
    section = after[3:after.index("## Localization: ekf")]
    assert "| stale | row |" not in section
    for run in results_table.bundled_runs():
        assert sum(line.startswith(f"| {run} | `huauv train") for line in section) == 1, run
    assert "bundled:sac-mlp-paper" in results_table.bundled_runs()
    assert (tmp_path / "training.png").stat().st_size > 10_000


def test_a_page_without_the_section_is_refused(tmp_path):
    page = tmp_path / "results.md"
    page.write_text("# Results\n")
    with pytest.raises(SystemExit, match="has no '## Training of the bundled policies' section"):
        results_table.replace_training_section(page)
