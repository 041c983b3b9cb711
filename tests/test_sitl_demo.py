"""`huauv demo`: SITL and navigator as two processes; env2 air-to-water and back, plots written,
and who flew each step (the learned policy or the BBA fallback) stated and consistent."""

from __future__ import annotations

import json
import subprocess
import sys

from test_sitl import ROOT


def _demo(tmp_path, policy: str, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "huauv_stack.cli", "demo", "--out", str(tmp_path), "--speedup", "max",
                           "--policy", policy, *extra], cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_demo_flies_both_legs(tmp_path):
    # the machinery with the BBA (the bundled policy's own quality is the evaluation's to show),
    # and a supervisor override passed on to both legs' navigator
    r = _demo(tmp_path, "bba", "--require-arrival", "--supervisor-param", "imminent_window_s=0")
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]  # exit 1 if a leg missed its target
    assert "2/2 legs reached the target" in r.stdout
    for leg in ("leg1_air-water", "leg2_water-air"):
        m = json.loads((tmp_path / f"{leg}.json").read_text())
        assert m["outcome"] == "arrived" and m["final_distance_autopilot_m"] < 0.6
        assert m["supervisor"]["params"]["imminent_window_s"] == 0.0  # the default is 2 s
        assert (tmp_path / f"{leg}.tlog").stat().st_size > 10_000
    for png in ("env2_air-water.png", "env2_water-air.png"):
        assert (tmp_path / png).stat().st_size > 10_000
    sitl = json.loads((tmp_path / "sitl.json").read_text())
    assert sitl["handler_errors"] == 0 and sitl["bad_datagrams"] == 0
    demo = json.loads((tmp_path / "demo.json").read_text())
    total = sum(leg["steps"] for leg in demo["per_leg"])
    assert demo["steps_by_mode"]["bba"] == total and demo["steps_by_mode"]["policy"] == 0
    assert f"bba flew {total} of {total} steps (no learned policy)" in r.stdout


def test_demo_says_who_flew(tmp_path):
    """The bundled learned policy under the supervisor: per leg, the steps by the policy and by
    the BBA add up to the leg's steps, every hand-over to the BBA has its reasons, and the lines
    printed say the same numbers as demo.json."""
    r = _demo(tmp_path, "bundled:sac-lstm")
    assert r.returncode == 0 and "Traceback" not in r.stderr, (r.stdout + r.stderr)[-3000:]  # it ran
    demo = json.loads((tmp_path / "demo.json").read_text())
    assert demo["learned"] and demo["legs"] >= 1
    for leg in demo["per_leg"]:
        by = leg["steps_by_mode"]
        assert by["policy"] + by["bba"] + by["hold"] + by["surface"] == leg["steps"], leg
        assert f"who flew: learned policy {by['policy']} steps, BBA {by['bba']}" in r.stdout
        for h in leg["handovers"]:
            assert h["reasons"] and h["from"] != h["to"]
            if h["to"] == "bba":
                assert all(why.split(":")[0] in leg["to_bba_reasons"] for why in h["reasons"])
        if by["bba"]:  # the BBA flew: a hand-over said so
            assert any(h["to"] == "bba" for h in leg["handovers"])
    tot = demo["steps_by_mode"]
    flown = sum(tot.values())
    assert f"the learned policy flew {tot['policy']} of {flown} steps" in r.stdout
    assert f"the BBA fallback {tot['bba']}" in r.stdout
    assert (tmp_path / "env2_air-water.png").stat().st_size > 10_000


def test_a_bad_supervisor_param_is_refused_before_anything_starts(tmp_path):
    r = _demo(tmp_path / "out", "bba", "--supervisor-param", "imminent_window_s=20")
    assert r.returncode == 2 and "--supervisor-param" in r.stderr and "imminent_window_s" in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()  # no SITL started, no folder made
