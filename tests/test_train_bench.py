"""`huauv bench train --json`: one JSON object keyed by algorithm with the throughput figures,
the projection at the default configuration (the one `huauv train` uses) and the float32
one-thread baseline measured in the same run."""

import json
import os
import subprocess
import sys

ALGOS = ("td3-lstm", "sac-lstm", "ddpg-mlp", "sac-mlp")
STEPS = 1500 * 500


def _matches_rounded_rates(projected_s: float, env_rate: float, grad_rate: float) -> bool:
    """projected = STEPS x (1/env + 1/grad) from the unrounded rates, which the JSON rounds to
    0.1 (and the projection to 1 s): it must lie within what those roundings allow. A slow host's
    grad rate of 14/s carries 0.4 % in its rounding, so a fixed relative tolerance does not hold."""
    lo = STEPS * (1 / (env_rate + 0.05) + 1 / (grad_rate + 0.05)) - 0.5
    hi = STEPS * (1 / (env_rate - 0.05) + 1 / (grad_rate - 0.05)) + 0.5
    return lo <= projected_s <= hi


def test_bench_train_quick_json():
    p = subprocess.run([sys.executable, "-m", "huauv_stack.cli", "bench", "train", "--json", "--quick"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    r = json.loads(p.stdout)
    assert set(r) >= set(ALGOS)
    assert r["cores"] == len(os.sched_getaffinity(0)) and r["torch_threads"] == 1
    for algo in ALGOS:
        v = r[algo]
        assert v["env_steps_per_s"] > 0 and v["grad_steps_per_s"] > 0 and v["batch_size"] == 256
        assert _matches_rounded_rates(v["projected_1500_episodes_s"], v["env_steps_per_s"], v["grad_steps_per_s"])
        assert v["projected_1500_episodes_s_train_every_4"] < v["projected_1500_episodes_s"]
        assert _matches_rounded_rates(v["projected_1500_episodes_s_float32"], v["env_steps_per_s"],
                                      v["grad_steps_per_s_float32"])
        ratio = v["projected_1500_episodes_s_float32"] / v["projected_1500_episodes_s"]
        assert abs(v["speedup_vs_float32"] - ratio) < 2e-3
        assert v["precision"] in ("bf16", "float32")
    assert r["td3-lstm"]["mode"] == "recurrent" and "grad_steps_per_s_single" in r["td3-lstm"]
    assert r["td3-lstm"]["precision_single"] == "float32"  # the one-step LSTM is faster in float32
    assert r["paper_gazebo_projected_1500_episodes_s"] == 1500 * 45
