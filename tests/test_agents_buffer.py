"""The shared replay buffer: uniform sampling, and sequence sampling whose windows never cross
an episode boundary nor the ring's write point, padded and masked at episode starts."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from huauv_stack.learn.agents import algo_module, make_agent
from huauv_stack.learn.agents.common import ReplayBuffer

torch.set_num_threads(1)
D, A = 26, 3


def fill(buf: ReplayBuffer, lengths, terminal_every: int = 3):
    """Episodes of the given lengths; obs = (episode, step, ...), next_obs = (episode, step + 1)."""
    stored = []
    for ep, n in enumerate(lengths):
        for t in range(n):
            o = np.zeros(D, np.float32)
            o[0], o[1], o[2] = ep, t, 1.0
            o2 = o.copy()
            o2[1] = t + 1
            a = np.array([ep, t, -1.0], np.float32)
            buf.add(o, a, 1000.0 * ep + t, o2, terminated=(t == n - 1 and ep % terminal_every == 0), episode=ep, step=t)
            stored.append((ep, t))
    return stored


def check_windows(buf: ReplayBuffer, s: dict, H: int, in_buffer: set):
    B = s["obs"].shape[0]
    assert s["obs"].shape == (B, H + 1, D) and s["act"].shape == (B, H, A)
    assert s["rew"].shape == s["done"].shape == s["mask"].shape == (B, H)
    for b in range(B):
        L = int(s["len"][b])
        assert 1 <= L <= H
        assert s["mask"][b].tolist() == [True] * L + [False] * (H - L)
        ep, first = s["obs"][b, 0, 0], s["obs"][b, 0, 1]
        for k in range(L):  # one episode, consecutive steps, actions and rewards aligned
            assert s["obs"][b, k, 0] == ep and s["obs"][b, k, 1] == first + k
            assert s["act"][b, k, 0] == ep and s["act"][b, k, 1] == first + k
            assert s["rew"][b, k] == 1000.0 * ep + first + k
        # the observation after the last transition is its next_obs
        assert s["obs"][b, L, 0] == ep and s["obs"][b, L, 1] == first + L
        assert not s["obs"][b, L + 1 :].any() and not s["act"][b, L:].any() and not s["rew"][b, L:].any()
        assert bool(s["start"][b]) == (first == 0)
        # maximal: the transition before the window is not in the buffer, or the window is full
        assert L == H or (int(ep), int(first) - 1) not in in_buffer


def test_sequence_windows_respect_episode_boundaries():
    rng = np.random.default_rng(0)
    lengths = rng.integers(1, 16, 60)
    buf = ReplayBuffer(200, D, A)
    stored = fill(buf, lengths)
    assert len(buf) == 200 and len(stored) > 400  # wrapped: the oldest data overwritten
    in_buffer = set(stored[-200:])
    s = buf.sample_sequences(3000, 8, rng)
    check_windows(buf, s, 8, in_buffer)
    # every stored transition ends some window, about uniformly
    ends = {(int(s["obs"][b, s["len"][b] - 1, 0]), int(s["obs"][b, s["len"][b] - 1, 1])) for b in range(3000)}
    assert ends <= in_buffer and len(ends) >= 195
    # windows cut at an episode start are padded (some), full windows exist (some)
    assert (s["len"] < 8).mean() > 0.2 and (s["len"] == 8).mean() > 0.2
    # done marks only episode ends
    d = s["done"] * s["mask"]
    assert np.all(d[d > 0] == 1.0)


@settings(max_examples=40, deadline=None)
@given(
    lengths=st.lists(st.integers(1, 12), min_size=1, max_size=30),
    capacity=st.integers(5, 80),
    H=st.integers(1, 10),
    seed=st.integers(0, 2**16),
)
def test_sequence_windows_property(lengths, capacity, H, seed):
    buf = ReplayBuffer(capacity, D, A)
    stored = fill(buf, lengths)
    check_windows(buf, buf.sample_sequences(64, H, np.random.default_rng(seed)), H, set(stored[-capacity:]))


def test_uniform_sample_and_state_roundtrip():
    rng = np.random.default_rng(1)
    buf = ReplayBuffer(50, D, A)
    fill(buf, [7, 9, 11, 30])
    s = buf.sample(500, rng)
    assert s["obs"].shape == (500, D) and s["act"].shape == (500, A) and s["rew"].shape == (500,)
    assert np.all(s["next_obs"][:, 1] == s["obs"][:, 1] + 1) and np.all(s["next_obs"][:, 0] == s["obs"][:, 0])
    other = ReplayBuffer(50, D, A)
    other.load_state_dict(buf.state_dict())
    assert other.ptr == buf.ptr and other.size == buf.size
    for k in ReplayBuffer.FIELDS:
        assert np.array_equal(getattr(other, k), getattr(buf, k))
    r1, r2 = np.random.default_rng(5), np.random.default_rng(5)
    a, b = buf.sample_sequences(32, 6, r1), other.sample_sequences(32, 6, r2)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(40, D, A).load_state_dict(buf.state_dict())


@pytest.mark.parametrize("algo", ["td3-lstm", "sac-lstm"])
def test_agent_batches_weight_only_real_positions(algo):
    """An LSTM agent's recurrent batch: loss weight only on real positions after the burn-in,
    or from the first position when the window starts its episode; weights sum to 1."""
    cfg = algo_module(algo).Config(window=6, burn_in=2, batch_size=64, lstm_hidden=8, hidden=(8,))
    agent = make_agent(algo, D, A, cfg, max_steps=1000, seed=0)
    buf = ReplayBuffer(300, D, A)
    fill(buf, np.random.default_rng(2).integers(1, 12, 60))
    b = agent.sample(buf)
    n = -(-64 // (6 - 2))
    assert b["obs"].shape == (n, 6, D) and b["next_obs"].shape == (n, 7, D) and b["off"] == 1
    w = b["w"][..., 0].numpy()
    assert w.sum() == pytest.approx(1.0, abs=1e-6)
    steps = b["obs"][..., 1] / agent.obs_scale[1] + agent.obs_offset[1]  # undo the (identity) scaling
    for i in range(n):
        starts_episode = float(steps[i, 0]) == 0.0
        real = b["act"][i, :, 2].numpy() == -1.0  # the marker in every stored action
        for k in range(6):
            assert (w[i, k] > 0) == (real[k] and (k >= 2 or starts_episode))
    single = make_agent(algo, D, A, algo_module(algo).Config(mode="single", batch_size=64, lstm_hidden=8, hidden=(8,)),
                        max_steps=1000, seed=0)
    b1 = single.sample(buf)
    assert b1["obs"].shape == (64, 1, D) and b1["next_obs"].shape == (64, 1, D) and b1["off"] == 0
