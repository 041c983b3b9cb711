"""benchmarks/average_snapshots.py: the mean of a run's last snapshots is a policy file that loads
and flies, its weights the element-wise mean of the snapshots'; snapshots of another
architecture or another run are refused by name."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from average_snapshots import average  # noqa: E402

from huauv_stack.companion.policy import load_policy, read_policy_file  # noqa: E402
from huauv_stack.learn.agents.common import save_policy  # noqa: E402

SNAPSHOT = ROOT / "benchmarks/ties1_probe/td3-lstm/seed_1/policies/episode_00150.npz"


def _shifted(tmp_path: Path, name: str, shift: float, **meta_changes) -> Path:
    """The shipped snapshot with every weight moved by `shift` (and meta keys replaced)."""
    params, meta = read_policy_file(SNAPSHOT)
    meta.pop("format")
    for key, value in meta_changes.items():
        meta[key] = value
    path = tmp_path / name
    save_policy(path, {k: v + shift for k, v in params.items()}, meta)
    return path


def test_the_mean_of_three_snapshots_is_their_element_wise_mean_and_a_policy_that_acts(tmp_path):
    paths = [_shifted(tmp_path, f"episode_{e:05d}.npz", s, run={**read_policy_file(SNAPSHOT)[1]["run"], "episode": e})
             for e, s in ((100, -0.01), (125, 0.0), (150, 0.04))]
    params, meta = average(paths)
    base = read_policy_file(SNAPSHOT)[0]
    for k, v in base.items():
        np.testing.assert_allclose(params[k], v + 0.01, atol=1e-6)
    assert meta["run"]["episode"] == 150 and meta["averaged_from"] == [str(p) for p in paths]
    out = tmp_path / "mean.npz"
    save_policy(out, params, meta)
    policy = load_policy(out)
    obs = np.zeros(26, np.float32)
    action = policy.act(obs)
    assert action.shape == (3,) and np.all(np.abs(action) <= 1.0)


def test_snapshots_of_another_run_or_shape_are_refused(tmp_path):
    a = _shifted(tmp_path, "a.npz", 0.0)
    other_run = _shifted(tmp_path, "b.npz", 0.0, run={**read_policy_file(SNAPSHOT)[1]["run"], "seed": 7})
    with pytest.raises(ValueError, match="another run"):
        average([a, other_run])
    lstm = ROOT / "huauv_stack/bundled/sac-mlp/policy.npz"
    with pytest.raises(ValueError, match="differ"):
        average([a, lstm])


def test_the_command_writes_a_run_folder_that_select_checkpoint_reads(tmp_path):
    run = tmp_path / "run"
    (run / "policies").mkdir(parents=True)
    for e, s in ((75, 0.02), (100, -0.02), (125, 0.0)):
        _shifted(run / "policies", f"episode_{e:05d}.npz", s)
    (run / "config.json").write_text(json.dumps({"algo": "td3-lstm"}))
    out = tmp_path / "avg"
    r = subprocess.run([sys.executable, "benchmarks/average_snapshots.py", str(run), "--last", "2", "--out", str(out)],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    written = out / "policies" / "episode_00125.npz"
    assert written.exists() and (out / "config.json").exists()
    params, meta = read_policy_file(written)
    base = read_policy_file(SNAPSHOT)[0]
    np.testing.assert_allclose(params["mean.bias"], base["mean.bias"] - 0.01, atol=1e-6)
    assert [Path(p).name for p in meta["averaged_from"]] == ["episode_00100.npz", "episode_00125.npz"]
    bad = subprocess.run([sys.executable, "benchmarks/average_snapshots.py", str(run), "--last", "5",
                          "--out", str(out)], cwd=ROOT, capture_output=True, text=True)
    assert bad.returncode == 2 and "--last 5" in bad.stderr and "3 snapshots" in bad.stderr
