"""An exported actor run by onnxruntime, for the companion computer (no torch, no mujoco).

`OnnxPolicy(path)` has the numpy Policy's interface (huauv_stack.companion.policy): `reset()` at
every episode start, then per 0.2 s step `act(obs[26]) -> action[3]` in [-1, 1], deterministic
(TD3/DDPG: tanh(mu); SAC: tanh of the Gaussian mean), with the same observation history: the
last `window` observations of the episode, from a zero LSTM state at the oldest one.

The model's input contract (written by `huauv export`, huauv_stack/learn/export.py):

    obs     float32 (1, W, 26)  raw observations (huauv_stack.companion.observation order and units, not
                                normalised: the policy's fixed normalisation is in the graph),
                                oldest first, left-aligned, zero-padded after the last real one
    length  int64   (1,)        how many rows of `obs` are real, 1 <= length <= W
    action  float32 (1, 3)      output: the action at row length - 1, policy units in [-1, 1]

W is the policy's window: 8 for the recurrent LSTM policies (the default), 1 for the
paper-faithful single-step LSTM and for the MLPs. Since an LSTM is causal, the zero rows after
`length` never reach the answer. The model's metadata_props hold "huauv_policy", a JSON
document: format (FORMAT below), algo, arch, mode, window, obs_dim, act_dim, stochastic, source.
"""

from __future__ import annotations

import json
import os
from collections import deque
from pathlib import Path

import numpy as np

from huauv_stack.companion.observation import check_observation

FORMAT = "huauv-onnx-policy/1"
META_KEY = "huauv_policy"
INPUT_OBS, INPUT_LENGTH, OUTPUT_ACTION = "obs", "length", "action"


def read_meta(session) -> dict:
    """The huauv_policy metadata of an onnxruntime session (ValueError if absent or foreign)."""
    props = session.get_modelmeta().custom_metadata_map
    if META_KEY not in props:
        raise ValueError(f"not a huauv policy model (no {META_KEY!r} metadata; export it with `huauv export`)")
    meta = json.loads(props[META_KEY])
    if meta.get("format") != FORMAT:
        raise ValueError(f"not a {FORMAT} model (format {meta.get('format')!r})")
    return meta


class OnnxPolicy:
    """`threads`: onnxruntime intra-op threads (1: one core, as the companion's budget assumes)."""

    def __init__(self, path: str | os.PathLike, threads: int = 1):
        import onnxruntime as ort

        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"{path}: no such ONNX file")
        so = ort.SessionOptions()
        so.intra_op_num_threads = int(threads)
        so.inter_op_num_threads = 1
        so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        so.log_severity_level = 3
        try:
            self.session = ort.InferenceSession(str(self.path), so, providers=["CPUExecutionProvider"])
        except Exception as err:  # onnxruntime raises its own exception types for a bad file
            raise ValueError(f"{path}: not an ONNX model ({err})") from None
        try:
            self.meta = read_meta(self.session)
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from None
        self.obs_dim, self.act_dim = int(self.meta["obs_dim"]), int(self.meta["act_dim"])
        self.window = int(self.meta["window"])
        inputs = {i.name: i.shape for i in self.session.get_inputs()}
        want = {INPUT_OBS: [1, self.window, self.obs_dim], INPUT_LENGTH: [1]}
        if inputs != want:
            raise ValueError(f"{path}: inputs {inputs} do not follow the contract {want}")
        self._obs = np.zeros((1, self.window, self.obs_dim), np.float32)
        self._len = np.ones(1, np.int64)
        self._hist: deque[np.ndarray] = deque(maxlen=self.window)

    @property
    def algo(self) -> str:
        return str(self.meta.get("algo", "?"))

    @property
    def arch(self) -> str:
        return str(self.meta.get("arch", "?"))

    def reset(self) -> None:
        """Forget the episode's history (call at every episode start)."""
        self._hist.clear()

    def window_inputs(self) -> dict[str, np.ndarray]:
        """The model's inputs for the current history (after at least one act())."""
        n = len(self._hist)
        self._obs[0, :n] = np.stack(self._hist)
        self._obs[0, n:] = 0.0
        self._len[0] = n
        return {INPUT_OBS: self._obs, INPUT_LENGTH: self._len}

    def act(self, obs: np.ndarray) -> np.ndarray:
        x = check_observation(obs, self.obs_dim)
        self._hist.append(x.copy())
        (out,) = self.session.run([OUTPUT_ACTION], self.window_inputs())
        return np.asarray(out[0], np.float32)
