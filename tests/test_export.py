"""`huauv export` and OnnxPolicy: the exported actor gives the torch actor's actions (to 1e-5) on
observations recorded from real env rollouts, with the same observation history, for every
algorithm and LSTM mode; it loads and runs with torch and mujoco unimportable."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from huauv_stack.companion import observation as ob
from huauv_stack.companion.onnx_policy import OnnxPolicy
from huauv_stack.companion.policy import load_policy
from huauv_stack.learn.agents import algo_module, make_agent
from huauv_stack.learn.agents.common import ReplayBuffer
from huauv_stack.learn.export import export_onnx, load_source

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parents[1]
D, A = ob.OBS_DIM, ob.ACT_DIM
VARIANTS = [("td3-lstm", "recurrent"), ("td3-lstm", "single"), ("sac-lstm", "recurrent"), ("sac-lstm", "single"),
            ("ddpg-mlp", None), ("sac-mlp", None)]
TOL = 1e-5


@pytest.fixture(scope="module")
def recorded():
    """Two episodes of real observations: the BBA flying env1 air-water and water-air with the
    EKF, wind and sensor noise (what a policy sees in evaluation)."""
    from huauv_stack.companion.bba import BBA, NavContext
    from huauv_stack.learn.env import NavEnv

    episodes = []
    for task, seed in (("air-water", 0), ("water-air", 1)):
        env = NavEnv(scenario="env1", task=task, mode="eval", localization="ekf", wind=True, sensor_noise=True)
        bba = BBA()
        obs, info = env.reset(seed=seed)
        seq = [obs]
        while True:
            ctx = NavContext(info["range_sensor"], float(info["position_m"][2]))
            obs, _r, term, trunc, info = env.step(bba.act(obs, ctx))
            seq.append(obs)
            if term or trunc:
                break
        assert info["arrived"]
        episodes.append(np.array(seq, np.float32))
    return episodes


def trained_agent(algo, mode, episodes, seed=0):
    """An agent of the default (paper) sizes, its weights moved off the init by a few updates,
    and its output layer rescaled so that its actions on `episodes` spread over [-1, 1] (an
    untrained actor answers near 0, where tanh is nearly linear and hides little)."""
    mod = algo_module(algo)
    cfg = mod.Config(mode=mode, batch_size=32) if mode else mod.Config(batch_size=32)
    agent = make_agent(algo, D, A, cfg, max_steps=5000, seed=seed, obs_low=ob.OBS_LOW, obs_high=ob.OBS_HIGH)
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(400, D, A)
    for i in range(400):
        buf.add(rng.uniform(ob.OBS_LOW, ob.OBS_HIGH), rng.uniform(-1, 1, A), rng.normal(),
                rng.uniform(ob.OBS_LOW, ob.OBS_HIGH), False, i // 40, i % 40)
    for t in range(8):
        agent.update(buf, t)
    pre = np.arctanh(np.clip(torch_actions(agent, episodes), -0.999, 0.999))  # the mean layer's output
    k = torch.from_numpy((0.6 / pre.std(axis=0)).astype(np.float32))
    mean = agent.nets["actor"].mean
    with torch.no_grad():  # pre' = k (pre - mu): an exact affine change of the last layer
        mean.weight.mul_(k[:, None])
        mean.bias.sub_(torch.from_numpy(pre.mean(axis=0).astype(np.float32))).mul_(k)
    return agent


def actions(policy_act, reset, episodes):
    out = []
    for seq in episodes:
        reset()
        out.append(np.array([policy_act(o) for o in seq]))
    return np.concatenate(out)


def torch_actions(agent, episodes):
    return actions(lambda o: agent.act(o, global_step=10**9, explore=False), agent.reset_episode, episodes)


@pytest.mark.parametrize("algo,mode", VARIANTS)
def test_onnx_matches_torch_and_numpy_on_recorded_observations(tmp_path, recorded, algo, mode):
    agent = trained_agent(algo, mode, recorded)
    agent.export_policy(tmp_path / "policy.npz")
    params, meta, _src = load_source(str(tmp_path / "policy.npz"))
    rep = export_onnx(params, meta, tmp_path / "p.onnx", check_windows=16)
    onnx_pol = OnnxPolicy(tmp_path / "p.onnx")
    want_window = 8 if mode == "recurrent" else 1
    assert onnx_pol.window == rep["window"] == want_window
    ref = torch_actions(agent, recorded)
    got = actions(onnx_pol.act, onnx_pol.reset, recorded)
    npy = load_policy(tmp_path / "policy.npz")
    num = actions(npy.act, npy.reset, recorded)
    assert got.shape == ref.shape == (sum(len(s) for s in recorded), A)
    assert np.abs(ref).max() > 0.8 and ref.std(axis=0).min() > 0.3  # the actions are not trivial
    print(f"\n{algo} {mode or 'mlp'}: {len(got)} recorded steps, |a| max {np.abs(ref).max():.2f} "
          f"std {ref.std(axis=0).round(2)}, max |onnx - torch| {np.abs(got - ref).max():.2e}, "
          f"max |onnx - numpy| {np.abs(got - num).max():.2e}")
    assert np.abs(got - ref).max() <= TOL
    assert np.abs(got - num).max() <= TOL


def test_history_is_the_numpy_policys_window(tmp_path, recorded):
    """Past the window the oldest observation drops out: an action depends on the last W only;
    and reset() forgets the episode."""
    agent = trained_agent("td3-lstm", "recurrent", recorded)
    agent.export_policy(tmp_path / "policy.npz")
    params, meta, _ = load_source(str(tmp_path / "policy.npz"))
    export_onnx(params, meta, tmp_path / "p.onnx", check_windows=8)
    pol = OnnxPolicy(tmp_path / "p.onnx")
    seq = recorded[0]
    pol.reset()
    full = [pol.act(o) for o in seq[:20]]
    pol.reset()
    tail = [pol.act(o) for o in seq[20 - 8 : 20]]  # a fresh episode fed only the last 8
    assert np.abs(full[-1] - tail[-1]).max() <= TOL
    pol.reset()
    assert np.abs(pol.act(seq[19]) - tail[-1]).max() > 1e-4  # one observation is not the window
    with pytest.raises(ValueError, match="shape"):
        pol.act(np.zeros(25))
    with pytest.raises(ValueError, match="NaN"):
        pol.act(np.full(26, np.nan))


def test_trained_run_checkpoint_and_policy_file_export_alike(tmp_path, recorded):
    """A real training run (runs/sac-lstm or runs/td3-lstm, copied: training may be writing it):
    the checkpoint, loaded through the agents' API, and its exported ONNX agree to 1e-5."""
    from huauv_stack.learn.agents.common import torch_load

    src = next((ROOT / "runs" / n for n in ("sac-lstm", "td3-lstm") if (ROOT / "runs" / n / "checkpoint.pt").is_file()),
               None)
    if src is None:
        pytest.skip("no training run under runs/ on this machine")
    run = tmp_path / "run"
    run.mkdir()
    for f in ("checkpoint.pt", "config.json"):
        shutil.copy2(src / f, run / f)
    params, meta, source = load_source(str(run))
    assert source.endswith("checkpoint.pt")
    export_onnx(params, meta, tmp_path / "run.onnx", check_windows=16)
    saved = json.loads((run / "config.json").read_text())
    mod = algo_module(saved["algo"])
    from huauv_stack.learn.agents.common import config_from_dict

    agent = mod.Agent(26, 3, config_from_dict(mod.Config, saved["config"]), max_steps=saved["max_steps"], seed=0,
                      obs_low=ob.OBS_LOW, obs_high=ob.OBS_HIGH)
    agent.load_state_dict(torch_load(run / "checkpoint.pt")["agent"])
    ref = torch_actions(agent, recorded)
    pol = OnnxPolicy(tmp_path / "run.onnx")
    got = actions(pol.act, pol.reset, recorded)
    print(f"\n{src.name} (trained, episode {meta['run']['episode']}): max |onnx - torch| {np.abs(got - ref).max():.2e}")
    assert np.abs(got - ref).max() <= TOL


NO_TORCH = """
import sys
class _Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('torch', 'mujoco', 'gymnasium'):
            raise ImportError('blocked: ' + name)
sys.meta_path.insert(0, _Block())
import numpy as np
from huauv_stack.companion.onnx_policy import OnnxPolicy
z = np.load(sys.argv[2])
pol = OnnxPolicy(sys.argv[1])
worst = 0.0
for ep in range(int(z['n'])):
    pol.reset()
    got = np.array([pol.act(o) for o in z[f'obs{ep}']])
    worst = max(worst, float(np.abs(got - z[f'ref{ep}']).max()))
assert 'torch' not in sys.modules and 'mujoco' not in sys.modules
print(worst)
"""


def test_onnx_policy_runs_without_torch(tmp_path, recorded):
    agent = trained_agent("sac-lstm", "recurrent", recorded)
    agent.export_policy(tmp_path / "policy.npz")
    params, meta, _ = load_source(str(tmp_path / "policy.npz"))
    export_onnx(params, meta, tmp_path / "p.onnx", check_windows=8)
    data = {"n": len(recorded)}
    for i, seq in enumerate(recorded):
        data[f"obs{i}"] = seq
        data[f"ref{i}"] = torch_actions(agent, [seq])
    np.savez(tmp_path / "rec.npz", **data)
    r = subprocess.run([sys.executable, "-c", NO_TORCH, str(tmp_path / "p.onnx"), str(tmp_path / "rec.npz")],
                       capture_output=True, text=True, timeout=120, cwd=ROOT,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr[-3000:]
    assert float(r.stdout.strip()) <= TOL


def _huauv(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "huauv_stack.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)


def test_cli_exports_a_run_folder_and_refuses_bad_input_in_one_line(tmp_path, recorded):
    agent = trained_agent("td3-lstm", "recurrent", recorded[:1])
    run = tmp_path / "run"
    agent.export_policy(run / "policy.npz")
    r = _huauv("export", "--policy", str(run), "--out", str(tmp_path / "td3.onnx"))
    assert r.returncode == 0, r.stderr
    assert "window 8" in r.stdout and "max |diff|" in r.stdout
    diff = float(r.stdout.rsplit("max |diff|", 1)[1].split()[0])
    assert diff <= TOL
    assert OnnxPolicy(tmp_path / "td3.onnx").algo == "td3-lstm"
    bad = [(["--policy", "bba", "--out", str(tmp_path / "x.onnx")], "not a network"),
           (["--policy", str(tmp_path / "none.npz"), "--out", str(tmp_path / "x.onnx")], "no such file"),
           (["--policy", str(tmp_path / "td3.onnx"), "--out", str(tmp_path / "x.onnx")], "already an ONNX"),
           (["--policy", str(run), "--out", str(tmp_path / "x.npz")], ".onnx"),
           (["--policy", str(tmp_path), "--out", str(tmp_path / "x.onnx")], "neither")]
    for args, what in bad:
        r = _huauv("export", *args)
        assert r.returncode == 2 and what in r.stderr and "Traceback" not in r.stderr, (args, r.stderr)
        assert r.stderr.strip().count("\n") == 0
    (tmp_path / "junk.onnx").write_bytes(b"not a model")
    with pytest.raises(ValueError, match="not an ONNX model"):
        OnnxPolicy(tmp_path / "junk.onnx")


def test_bench_policy_json_fields():
    r = _huauv("bench", "policy", "--json", "--quick")
    assert r.returncode == 0, r.stderr
    b = json.loads(r.stdout)
    print(f"\nbench policy --quick: {b}")
    assert b["window"] == 8 and b["threads"] == 1 and b["steps"] >= 300
    assert 0 < b["onnx_us"] < 5000 and 0 < b["torch_us"] < 20000 and 0 < b["numpy_us"] < 10000
    assert b["max_abs_diff"] <= TOL
