"""`huauv bench ekf`: the figures exist, are medians of real timings, and add up to the CPU
fraction it reports. The goal itself (a 200 Hz IMU plus the aiding updates cost < 2 % of one core)
is the benchmark's to measure, not a unit test's: the quick run's single repetition read 0.019 to
0.024 on a quiet 2-core AMD EPYC host where the full `huauv bench ekf` reads 0.012 (session 16)."""

from __future__ import annotations

import json
import subprocess
import sys

from huauv_stack.benches import ekf


def test_bench_figures_are_real_timings_that_add_up():
    r = ekf.run(quick=True)
    assert {"predict_us", "update_us", "cpu_fraction_200hz"} <= set(r)
    assert 0 < r["predict_us"] < 1000 and 0 < r["update_us"] < 1000
    assert r["samples"]["imu"] > 1000 and r["samples"]["position3"] > 100
    expected = (
        200 * (r["predict_us"] + r["attitude_us"])
        + 10 * r["update_us"] + 50 * r["update_scalar_us"]
    ) * 1e-6
    assert abs(r["cpu_fraction_200hz"] - expected) < 1e-4
    print(json.dumps(r))


def test_bench_runs_without_mujoco_or_torch():
    code = (
        "import sys, json\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('mujoco', 'torch'):\n"
        "            raise ModuleNotFoundError(name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "from huauv_stack.benches import ekf\n"
        "print(json.dumps(ekf.run(quick=True)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "predict_us" in json.loads(out.stdout)
