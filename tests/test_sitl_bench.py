"""`huauv bench sitl --json`: one JSON object with the issue's fields, in their units."""

from __future__ import annotations

import json
import subprocess
import sys

from test_sitl import ROOT


def test_bench_sitl_json():
    r = subprocess.run([sys.executable, "-m", "huauv_stack.cli", "bench", "sitl", "--json", "--quick"], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert {"lockstep_speedup", "setpoint_latency_ms"} <= set(out)
    assert "arrived" in out["mission"]
    # the latency goal (under one 10 ms control tick) holds even on a busy machine; the 20x
    # speedup goal is the benchmark's to show (it varies with the load on a shared machine),
    # here it must at least be well above real time
    assert out["setpoint_latency_ms"] < out["control_tick_ms"]
    assert out["lockstep_speedup"] > 5.0 and out["lockstep_speedup_minimal_companion"] > 5.0
