"""Every Python code block of README.md runs as it stands (issue 15): each in its own process,
in an empty folder (what it writes stays there), with the repository on the path."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCKS = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)


def test_readme_has_the_library_examples():
    text = (ROOT / "README.md").read_text()
    assert "## Use it as a library" in text and len(BLOCKS) >= 4
    for what in ("GeometricController", "huauv/Nav-v0", "RelativeEkf", "OnnxPolicy"):
        assert any(what in b for b in BLOCKS), what


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_block_runs(index, tmp_path):
    code = BLOCKS[index]
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, f"README block {index}:\n{code}\n--- stderr:\n{r.stderr[-3000:]}"
    assert r.stdout.strip(), f"README block {index} printed nothing"
