"""A trained actor as a numpy object, for evaluation and for the companion computer (which ships
neither torch nor mujoco): `load_policy(path) -> Policy`, then per episode `reset()` and per
0.2 s step `act(obs[26]) -> action[3] in [-1, 1]`, deterministic (TD3/DDPG: tanh(mu); SAC: tanh
of the Gaussian mean). Recurrent state (the observation window) is kept inside the object.

The file is a .npz without pickles: the actor's parameters under "p/<name>" (the names of
huauv_stack.learn.agents.networks.Actor) and "meta", a JSON document: format, algo, arch ("mlp" or
"lstm"), window (observations the LSTM sees, 1 in the paper-faithful mode), obs_dim, act_dim,
obs_offset and obs_scale (the fixed input normalisation), the training run's details.
"""

from __future__ import annotations

import json
import os
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np

from huauv_stack.companion.observation import check_observation

FORMAT = "huauv-policy/1"
POLICY_FILE = "policy.npz"


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


class Policy:
    def __init__(self, params: dict[str, np.ndarray], meta: dict[str, Any]):
        if meta.get("format") != FORMAT:
            raise ValueError(f"not a {FORMAT} policy (format {meta.get('format')!r})")
        self.meta = meta
        self.obs_dim, self.act_dim = int(meta["obs_dim"]), int(meta["act_dim"])
        self.window = int(meta.get("window", 1))
        self.arch = meta["arch"]
        f32 = {k: np.asarray(v, np.float32) for k, v in params.items()}
        self._offset = np.asarray(meta["obs_offset"], np.float32)
        self._scale = np.asarray(meta["obs_scale"], np.float32)
        if self.arch == "lstm":
            self._wih = f32["lstm.weight_ih_l0"].T.copy()
            self._whh = f32["lstm.weight_hh_l0"].T.copy()
            self._b = f32["lstm.bias_ih_l0"] + f32["lstm.bias_hh_l0"]
            self._nh = self._whh.shape[0]
        elif self.arch != "mlp":
            raise ValueError(f"unknown policy arch {self.arch!r}")
        layers = []
        i = 0
        while f"body.{i}.weight" in f32:
            layers.append((f32[f"body.{i}.weight"].T.copy(), f32[f"body.{i}.bias"]))
            i += 2  # Linear, ReLU, Linear, ReLU, ...
        self._body = layers
        self._mean = (f32["mean.weight"].T.copy(), f32["mean.bias"])
        self._hist: deque[np.ndarray] = deque(maxlen=self.window)

    @property
    def algo(self) -> str:
        return str(self.meta.get("algo", "?"))

    def reset(self) -> None:
        """Forget the episode's history (call at every episode start)."""
        self._hist.clear()

    def act(self, obs: np.ndarray) -> np.ndarray:
        x = check_observation(obs, self.obs_dim)
        x = (x - self._offset) * self._scale
        if self.arch == "lstm":
            self._hist.append(x)
            h = np.zeros(self._nh, np.float32)
            c = np.zeros(self._nh, np.float32)
            n = self._nh
            for xt in self._hist:
                g = xt @ self._wih + h @ self._whh + self._b
                i, f, gg, o = _sigmoid(g[:n]), _sigmoid(g[n : 2 * n]), np.tanh(g[2 * n : 3 * n]), _sigmoid(g[3 * n :])
                c = f * c + i * gg
                h = o * np.tanh(c)
            x = h
        for w, b in self._body:
            x = np.maximum(x @ w + b, 0.0)
        w, b = self._mean
        return np.tanh(x @ w + b).astype(np.float32)


def read_policy_file(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict]:
    """(parameters as stored, meta) of a .npz policy file; ValueError naming it if it is not one."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(bytes(z["meta"]).decode())
            params = {k[2:]: z[k] for k in z.files if k.startswith("p/")}
    except (OSError, ValueError, KeyError) as err:
        raise ValueError(f"{path}: not a policy file ({err})") from None
    return params, meta


def load_policy(path: str | os.PathLike) -> Policy:
    """A policy from a .npz policy file or a training run folder (its policy.npz)."""
    p = Path(path)
    if p.is_dir():
        p = p / POLICY_FILE
    if not p.exists():
        raise FileNotFoundError(f"{path}: no policy file (expected a .npz or a run folder with {POLICY_FILE})")
    return Policy(*read_policy_file(p))
