"""`huauv demo`: SITL and navigator as two processes; env2 air-to-water and back, plots written."""

from __future__ import annotations

import json
import subprocess
import sys

from test_sitl import ROOT


def test_demo_flies_both_legs(tmp_path):
    # the machinery with the BBA (the bundled policy's own quality is the evaluation's to show)
    r = subprocess.run([sys.executable, "-m", "huauv_stack.cli", "demo", "--out", str(tmp_path), "--speedup", "max",
                        "--policy", "bba"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    assert "2/2 legs reached the target" in r.stdout
    for leg in ("leg1_air-water", "leg2_water-air"):
        m = json.loads((tmp_path / f"{leg}.json").read_text())
        assert m["outcome"] == "arrived" and m["final_distance_autopilot_m"] < 0.6
        assert (tmp_path / f"{leg}.tlog").stat().st_size > 10_000
    for png in ("env2_air-water.png", "env2_water-air.png"):
        assert (tmp_path / png).stat().st_size > 10_000
    sitl = json.loads((tmp_path / "sitl.json").read_text())
    assert sitl["handler_errors"] == 0 and sitl["bad_datagrams"] == 0
