"""Cost of one LSTM policy step (one 0.2 s navigation step's act(obs)) on one thread, in the
three runtimes a policy has: torch (the training agent's deterministic act), onnxruntime (the
exported model, huauv_stack.companion.onnx_policy) and numpy (huauv_stack.companion.policy).

The policy is TD3-LSTM at the default (paper) sizes in the default recurrent mode: a 128-unit
LSTM over the last 8 observations, a 256 dense layer, 3 outputs; its weights are a fresh
initialisation (the cost does not depend on the values). Each runtime keeps its own
observation history, so a step costs the whole window, as in flight. Observations are drawn
uniformly in the observation space, episodes of 100 steps (reset between them); figures are
medians of per-step wall times (perf_counter). `max_abs_diff` is the largest difference between
the onnxruntime and torch actions over the timed steps.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def _time_steps(reset, act, episodes: list[np.ndarray]) -> tuple[list[float], np.ndarray]:
    clock = time.perf_counter
    times, out = [], []
    for ep in episodes:
        reset()
        for o in ep:
            t0 = clock()
            a = act(o)
            times.append(clock() - t0)
            out.append(a)
    return times, np.array(out)


def run(quick: bool = False) -> dict:
    import torch

    from huauv_stack.companion import observation as ob
    from huauv_stack.companion.onnx_policy import OnnxPolicy
    from huauv_stack.companion.policy import load_policy
    from huauv_stack.learn.agents import make_agent
    from huauv_stack.learn.export import export_onnx, load_source

    torch.set_num_threads(1)
    agent = make_agent("td3-lstm", ob.OBS_DIM, ob.ACT_DIM, max_steps=10**6, seed=0, obs_low=ob.OBS_LOW,
                       obs_high=ob.OBS_HIGH)
    rng = np.random.default_rng(0)
    n_eps = 3 if quick else 10
    episodes = [rng.uniform(ob.OBS_LOW, ob.OBS_HIGH, (100, ob.OBS_DIM)).astype(np.float32) for _ in range(n_eps)]
    with tempfile.TemporaryDirectory() as tmp:
        agent.export_policy(Path(tmp) / "policy.npz")
        params, meta, src = load_source(str(Path(tmp) / "policy.npz"))
        export_onnx(params, meta, Path(tmp) / "policy.onnx", src, check_windows=8)
        onnx_pol = OnnxPolicy(Path(tmp) / "policy.onnx", threads=1)
        np_pol = load_policy(Path(tmp) / "policy.npz")

    def torch_act(o):
        return agent.act(o, global_step=10**9, explore=False)

    runners = {"torch": (agent.reset_episode, torch_act), "onnx": (onnx_pol.reset, onnx_pol.act),
               "numpy": (np_pol.reset, np_pol.act)}
    for reset, act in runners.values():  # warm up (allocations, onnxruntime's first run)
        _time_steps(reset, act, episodes[:1])
    times: dict[str, list[float]] = {k: [] for k in runners}
    acts: dict[str, list[np.ndarray]] = {k: [] for k in runners}
    for _ in range(1 if quick else 3):  # interleave the runtimes so that load drifts hit all alike
        for k, (reset, act) in runners.items():
            t, a = _time_steps(reset, act, episodes)
            times[k].extend(t)
            acts[k].append(a)
    med = {k: statistics.median(v) * 1e6 for k, v in times.items()}
    diff = max(float(np.abs(a - b).max()) for a, b in zip(acts["onnx"], acts["torch"], strict=True))
    return {
        "torch_us": round(med["torch"], 1),
        "onnx_us": round(med["onnx"], 1),
        "numpy_us": round(med["numpy"], 1),
        "onnx_speedup_vs_torch": round(med["torch"] / med["onnx"], 2),
        "policy": "td3-lstm recurrent (window 8, LSTM 128, dense 256)",
        "window": int(meta["window"]),
        "threads": 1,
        "steps": len(times["torch"]),
        "max_abs_diff": float(f"{diff:.3g}"),
    }
