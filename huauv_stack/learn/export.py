"""A trained actor as an ONNX model for the companion
computer, which runs it with onnxruntime and no torch (huauv_stack/companion/onnx_policy.py holds the
model's input contract and the runtime). `huauv export` (huauv_stack/commands/export.py) calls it.

P is bundled:NAME, a training run folder (its policy.npz, else its checkpoint.pt), a policy .npz
(what training writes) or a checkpoint.pt (with the run's config.json beside it). The actor is
rebuilt as the torch module training used (huauv_stack.learn.agents.networks.Actor) with those
weights, wrapped with the fixed observation normalisation and the deterministic head (tanh of
the mean), and traced by torch.onnx (the TorchScript exporter, opset 17: the torch.export-based
one needs onnxscript, which this project does not ship). After writing, the model is run with
onnxruntime on random observation windows of every length 1..W and compared with the torch
actor; the export fails if any action differs by more than `--tolerance` (1e-5).
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from huauv_stack.errors import UserError

OPSET = 17
TOLERANCE = 1e-5


# -- where the weights come from ------------------------------------------------------------


def _read_npz(path: Path) -> tuple[dict[str, np.ndarray], dict]:
    from huauv_stack.companion.policy import FORMAT, read_policy_file

    try:
        stored, meta = read_policy_file(path)
    except ValueError as err:
        raise UserError(f"--policy {err}") from None
    params = {k: np.asarray(v, np.float32) for k, v in stored.items()}
    if meta.get("format") != FORMAT:
        raise UserError(f"--policy {path}: not a {FORMAT} policy (format {meta.get('format')!r})")
    return params, meta


def _read_checkpoint(path: Path) -> tuple[dict[str, np.ndarray], dict]:
    """The actor of a training checkpoint, through the agents' own API (config.json beside it)."""
    from huauv_stack.companion import observation as ob
    from huauv_stack.learn.agents import algo_module
    from huauv_stack.learn.agents.common import config_from_dict, torch_load
    from huauv_stack.learn.trainer import CKPT_FORMAT, CONFIG

    cfg_path = path.parent / CONFIG
    if not cfg_path.is_file():
        raise UserError(f"--policy {path}: a checkpoint needs its run's {CONFIG} beside it")
    saved = json.loads(cfg_path.read_text())
    try:
        mod = algo_module(saved["algo"])
        cfg = config_from_dict(mod.Config, saved["config"], str(cfg_path))
    except (KeyError, ValueError) as err:
        raise UserError(f"--policy {path}: {err}") from None
    ck = torch_load(path)
    if not isinstance(ck, dict) or ck.get("format") != CKPT_FORMAT:
        raise UserError(f"--policy {path}: not a training checkpoint")
    agent = mod.Agent(int(saved["obs_dim"]), int(saved["act_dim"]), cfg, max_steps=int(saved.get("max_steps", 1)),
                      seed=int(saved.get("seed", 0)), obs_low=ob.OBS_LOW, obs_high=ob.OBS_HIGH)
    agent.load_state_dict(ck["agent"])
    meta = {"format": "huauv-policy/1", **agent.policy_meta(),
            "run": {"checkpoint": str(path), "episode": ck.get("episode"), "global_step": ck.get("global_step")}}
    return agent.policy_params(), meta


def load_source(spec: str) -> tuple[dict[str, np.ndarray], dict, str]:
    """(actor parameters, policy meta, the file they came from) for a --policy spec."""
    from huauv_stack.companion.loader import resolve_policy_path
    from huauv_stack.companion.policy import POLICY_FILE
    from huauv_stack.learn.trainer import CHECKPOINT

    if spec == "bba":
        raise UserError("--policy bba: the BBA is not a network; the companion runs it as it is")
    path = resolve_policy_path(spec)
    if path.is_dir():
        if (path / POLICY_FILE).is_file():
            path = path / POLICY_FILE
        elif (path / CHECKPOINT).is_file():
            path = path / CHECKPOINT
        else:
            raise UserError(f"--policy {spec}: {path} holds neither {POLICY_FILE} nor {CHECKPOINT} (not trained yet?)")
    if path.suffix == ".onnx":
        raise UserError(f"--policy {spec}: already an ONNX model")
    if path.suffix == ".pt":
        params, meta = _read_checkpoint(path)
    else:
        params, meta = _read_npz(path)
    return params, meta, str(path)


# -- the torch module that is traced --------------------------------------------------------


def build_actor(params: dict[str, np.ndarray], meta: dict):
    """The training-time torch Actor with these weights (sizes read from the parameters)."""
    import torch

    from huauv_stack.learn.agents.networks import Actor

    lstm_hidden = int(params["lstm.weight_hh_l0"].shape[1]) if "lstm.weight_hh_l0" in params else 0
    if (meta.get("arch") == "lstm") != (lstm_hidden > 0):
        raise ValueError(f"policy arch {meta.get('arch')!r} does not match its parameters")
    hidden, i = [], 0
    while f"body.{i}.weight" in params:
        hidden.append(int(params[f"body.{i}.weight"].shape[0]))
        i += 2
    actor = Actor(int(meta["obs_dim"]), int(meta["act_dim"]), tuple(hidden), lstm_hidden,
                  stochastic="log_std.weight" in params)
    actor.load_state_dict({k: torch.from_numpy(np.asarray(v, np.float32)) for k, v in params.items()}, strict=True)
    return actor.eval()


def exportable(actor, meta: dict):
    """obs (1, W, D) raw + length (1,) -> the deterministic action (1, A) at row length - 1."""
    import torch
    from torch import nn

    class DeterministicWindowActor(nn.Module):
        def __init__(self):
            super().__init__()
            self.actor = actor
            self.register_buffer("offset", torch.tensor(meta["obs_offset"], dtype=torch.float32))
            self.register_buffer("scale", torch.tensor(meta["obs_scale"], dtype=torch.float32))

        def forward(self, obs: torch.Tensor, length: torch.Tensor) -> torch.Tensor:
            x = (obs - self.offset) * self.scale
            feats = self.actor.features(x)  # (1, W, F): the LSTM from a zero state, or x itself
            f = torch.index_select(feats, 1, length - 1)[:, 0]
            return torch.tanh(self.actor.mean(self.actor.body(f)))  # TD3/DDPG: tanh(mu); SAC: tanh(mean)

    return DeterministicWindowActor().eval()


def torch_window_action(module, window: np.ndarray, n: int) -> np.ndarray:
    import torch

    with torch.no_grad():
        return module(torch.from_numpy(window), torch.tensor([n], dtype=torch.int64)).numpy()[0]


def export_onnx(params: dict[str, np.ndarray], meta: dict, out: str | Path, source: str = "",
                check_windows: int = 64, tolerance: float = TOLERANCE, seed: int = 0) -> dict:
    """Write the ONNX model; returns a report with the parity check's largest difference."""
    import io

    import onnx
    import torch

    from huauv_stack.companion.onnx_policy import FORMAT, INPUT_LENGTH, INPUT_OBS, META_KEY, OUTPUT_ACTION, OnnxPolicy
    from huauv_stack.learn.agents.common import atomic_write_bytes

    window = int(meta.get("window", 1)) if meta.get("arch") == "lstm" else 1
    obs_dim = int(meta["obs_dim"])
    module = exportable(build_actor(params, meta), meta)
    example = (torch.zeros(1, window, obs_dim), torch.tensor([window], dtype=torch.int64))
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation and batch-size notes
        torch.onnx.export(module, example, buf, dynamo=False, opset_version=OPSET,
                          input_names=[INPUT_OBS, INPUT_LENGTH], output_names=[OUTPUT_ACTION], do_constant_folding=True)
    model = onnx.load_from_string(buf.getvalue())
    info = {"format": FORMAT, "algo": meta.get("algo", "?"), "arch": meta.get("arch"), "mode": meta.get("mode"),
            "window": window, "obs_dim": obs_dim, "act_dim": int(meta["act_dim"]),
            "stochastic": bool(meta.get("stochastic", "log_std.weight" in params)), "source": source,
            "run": meta.get("run")}
    onnx.helper.set_model_props(model, {META_KEY: json.dumps(info, default=str)})
    model.doc_string = (f"huauv policy {info['algo']} ({info['arch']}, window {window}): obs (1, {window}, {obs_dim}) "
                        f"float32 raw, length (1,) int64 -> action (1, {info['act_dim']}) in [-1, 1]")
    onnx.checker.check_model(model)
    out = Path(out)
    atomic_write_bytes(out, model.SerializeToString())

    # parity: onnxruntime against the torch module on random windows of every length
    from huauv_stack.companion import observation as ob

    pol = OnnxPolicy(out)
    rng = np.random.default_rng(seed)
    worst = 0.0
    for k in range(max(check_windows, window)):
        n = 1 + k % window
        w = np.zeros((1, window, obs_dim), np.float32)
        w[0, :n] = rng.uniform(ob.OBS_LOW, ob.OBS_HIGH, (n, obs_dim)) if obs_dim == ob.OBS_DIM else \
            rng.normal(0.0, 1.0, (n, obs_dim))
        (a_onnx,) = pol.session.run([OUTPUT_ACTION], {INPUT_OBS: w, INPUT_LENGTH: np.array([n], np.int64)})
        worst = max(worst, float(np.max(np.abs(a_onnx[0] - torch_window_action(module, w, n)))))
    if not worst <= tolerance:
        out.unlink(missing_ok=True)
        raise ValueError(f"exported model differs from the torch actor by {worst:.3g} > {tolerance:g}")
    return {**info, "out": str(out), "bytes": out.stat().st_size, "parity_windows": max(check_windows, window),
            "max_abs_diff": worst}
