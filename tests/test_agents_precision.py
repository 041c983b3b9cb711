"""The bf16 fast path learns as float32 does.

A critic of the default (paper) size, trained 5,000 Adam steps on the same fixed batches under
bfloat16 autocast (float32 master weights, float32 output layer: agents.base.autocast and
networks.full_precision), ends where the float32 one ends: on held-out inputs the two critics'
predictions differ by a small fraction of the targets' spread and bf16 fits as well.

The tolerance, 6% of the targets' spread (rms), is float32's own: two float32 critics from the
same start, one seeing the same batches in an order shifted by one, differ by 3.9% (MLP) and
6.7% (LSTM) on the held-out inputs. Measured
bf16 vs float32: 2.0% / 3.0% (LSTM, training / held-out), 3.8% / 4.4% (MLP).
Also: what "auto" resolves to, one-line errors, and fused Adam surviving a checkpoint load.
"""

import math

import pytest
import torch

from huauv_stack.learn.agents import algo_module, make_agent
from huauv_stack.learn.agents.base import cpu_has_bf16_matmul, resolve_precision
from huauv_stack.learn.agents.networks import Critic

torch.set_num_threads(1)

STEPS = 5_000
N_BATCHES = 32


U1 = torch.linspace(-1.0, 1.0, 26) / 3.0
U2 = torch.cos(torch.arange(26.0)) / 3.0


def _data(shape_lead: tuple[int, ...], seed: int):
    """Inputs in the normalised range [-1, 1] and a smooth target of Q's scale (about -20..80)."""
    g = torch.Generator().manual_seed(seed)
    obs = torch.rand(*shape_lead, 26, generator=g) * 2 - 1
    act = torch.rand(*shape_lead, 3, generator=g) * 2 - 1
    y = (30.0 + 25.0 * torch.tanh(obs @ U1)[..., None] + 15.0 * torch.tanh(obs @ U2)[..., None] * act[..., :1]
         + 10.0 * act.sum(-1, keepdim=True))
    if obs.dim() == 3:  # a recurrent critic: the target at position k also depends on the step before
        y = y + 5.0 * torch.roll(obs[..., :1], 1, dims=1)
    return obs, act, y


def _train(net: Critic, batches, bf16: bool) -> Critic:
    opt = torch.optim.Adam(net.parameters(), lr=1e-3, fused=True)
    for k in range(STEPS):
        obs, act, y = batches[k % len(batches)]
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss = ((net(obs, act) - y) ** 2).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            torch.clear_autocast_cache()
    return net


@pytest.mark.slow  # about 40 CPU s
@pytest.mark.parametrize("arch", ["lstm-recurrent", "mlp"])
def test_bf16_critic_matches_float32_after_5000_steps(arch):
    if not cpu_has_bf16_matmul():
        pytest.skip("no native bf16 matmul on this CPU: precision=auto trains in float32 here")
    torch.manual_seed(0)
    if arch == "mlp":  # the MLP agents' critic, 512-512, batch 64
        lead, make = (64,), (lambda: Critic(26, 3, (512, 512)))
    else:  # the LSTM agents' critic, 128 + 256, 16 windows of 8
        lead, make = (16, 8), (lambda: Critic(26, 3, (256,), lstm_hidden=128))
    batches = [_data(lead, seed) for seed in range(N_BATCHES)]
    held_obs, held_act, held_y = _data((256,) if arch == "mlp" else (64, 8), 99)
    f32 = make()
    b16 = make()
    b16.load_state_dict(f32.state_dict())  # the same start
    _train(f32, batches, bf16=False)
    _train(b16, batches, bf16=True)
    train_obs, train_act, train_y = (torch.cat(x) for x in zip(*batches, strict=True))
    for name, (obs, act, y) in (("training batches", (train_obs, train_act, train_y)),
                                ("held-out", (held_obs, held_act, held_y))):
        with torch.no_grad():  # evaluated in float32, as the exported policy's critic would be
            q32, q16 = f32(obs, act), b16(obs, act)
        spread = y.std().item()
        diff_rel = (q16 - q32).pow(2).mean().sqrt().item() / spread
        err32 = (q32 - y).pow(2).mean().sqrt().item() / spread
        err16 = (q16 - y).pow(2).mean().sqrt().item() / spread
        print(f"{arch}, {name}: rms(q_bf16 - q_f32) / std(y) = {diff_rel:.4f}; rms error / std(y): "
              f"float32 {err32:.4f}, bf16 {err16:.4f}")
        assert err32 < 0.2  # the float32 critic did learn the target (a constant guess gives 1.0)
        assert diff_rel < 0.06  # the two critics agree as closely as float32 agrees with itself
        assert err16 < err32 + 0.02  # and fits the targets as well (Adam's last steps move either by a few %)


def test_auto_precision_resolves_by_architecture_and_size():
    expect_bf16 = "bf16" if cpu_has_bf16_matmul() else "float32"
    for algo in ("td3-lstm", "sac-lstm", "ddpg-mlp", "sac-mlp"):  # the paper's sizes
        assert make_agent(algo, 26, 3, max_steps=100).precision == expect_bf16
        assert make_agent(algo, 26, 3, algo_module(algo).Config(precision="float32"), max_steps=100).precision \
            == "float32"
    td3, ddpg = algo_module("td3-lstm").Config, algo_module("ddpg-mlp").Config
    assert resolve_precision(td3(mode="single"), "lstm") == "float32"
    assert resolve_precision(td3(lstm_hidden=32, hidden=(64,)), "lstm") == "float32"  # the tiny reach tests'
    assert resolve_precision(ddpg(actor_hidden=(64, 64), critic_hidden=(64, 64)), "mlp") == "float32"
    assert resolve_precision(td3(mode="single", precision="bf16"), "lstm") == "bf16"  # asked for, given


def test_bad_precision_is_one_line_error():
    from huauv_stack.learn.agents.common import config_from_dict

    for algo in ("td3-lstm", "sac-lstm", "ddpg-mlp", "sac-mlp"):
        with pytest.raises(ValueError, match=r"^cfg: precision must be one of \('auto', 'bf16', 'float32'\), "
                                             r"got 'fp16'$"):
            config_from_dict(algo_module(algo).Config, {"precision": "fp16"}, source="cfg")


def test_fused_adam_survives_loading_an_unfused_checkpoint():
    cfg = algo_module("ddpg-mlp").Config(actor_hidden=(8,), critic_hidden=(8,))
    a = make_agent("ddpg-mlp", 26, 3, cfg, max_steps=100)
    state = a.state_dict()
    for g in state["optims"]["q"]["param_groups"]:  # as a checkpoint written before fused Adam
        g["fused"], g["foreach"] = None, None
    b = make_agent("ddpg-mlp", 26, 3, cfg, max_steps=100, seed=1)
    b.load_state_dict(state)
    assert all(g["fused"] for o in b.optims.values() for g in o.param_groups)
    assert math.isclose(b.optims["q"].param_groups[0]["lr"], 1e-3)


def test_run_saved_before_precision_resumes_in_float32(tmp_path):
    """A run folder whose config.json predates Config.precision resumes (no 'different config'
    refusal) and goes on in float32, the precision it was trained in."""
    import json

    import gymnasium as gym

    import huauv_stack.learn.env  # noqa: F401  registers huauv/Nav-v0
    from huauv_stack.learn.trainer import CONFIG, RunSpec, train

    def make_env():
        return gym.make("huauv/Nav-v0", scenario="env1", max_steps=5)

    cfg = {"actor_hidden": [8], "critic_hidden": [8], "start_steps": 3, "batch_size": 4}
    train(RunSpec(algo="ddpg-mlp", seed=0, episodes=2, config=dict(cfg)), tmp_path, make_env=make_env,
          progress=False, tensorboard=False)
    saved = json.loads((tmp_path / CONFIG).read_text())
    assert saved["config"]["precision"] == "auto" and saved["train_precision"] == "float32"  # 8 units: float32
    del saved["config"]["precision"]  # as written before issue 13
    (tmp_path / CONFIG).write_text(json.dumps(saved))
    spec = RunSpec(algo="ddpg-mlp", seed=0, episodes=2, config=saved["config"])
    train(spec, tmp_path, make_env=make_env, resume=True, progress=False, tensorboard=False)
    assert spec.config["precision"] == "float32"
