from __future__ import annotations

import numpy as np
import pytest

from sslrl_core.replay import FrameReplayBuffer


def _episodes(rng, lengths, k=3, c=3, s=8, action_dim=2):
    """Yields env-like episodes: stacked observations built naively, as a FrameStack wrapper does."""
    for length in lengths:
        frames = [rng.integers(0, 256, (c, s, s), dtype=np.uint8) for _ in range(length + 1)]

        def stack(t, frames=frames):
            return np.concatenate([frames[max(t - k + 1 + i, 0)] for i in range(k)])

        steps = [(rng.uniform(-1, 1, action_dim).astype(np.float32), float(rng.normal()), stack(t + 1))
                 for t in range(length)]
        yield stack(0), steps


def _fill(buf, rng, lengths, terminated_last=False):
    naive = []
    c = buf.frame_channels
    s = buf.obs_shape[-1]
    for first, steps in _episodes(rng, lengths, k=buf.frame_stack, c=c, s=s, action_dim=buf.action_shape[0]):
        buf.add_reset(first)
        obs = first
        for i, (action, reward, next_obs) in enumerate(steps):
            last = i == len(steps) - 1
            buf.add(action, reward, next_obs, terminated=last and terminated_last, truncated=last)
            naive.append((obs, action, reward, next_obs, 0.0 if (last and terminated_last) else 1.0))
            obs = next_obs
    return naive


def test_stacks_equal_naive_stacking_across_episode_ends():
    rng = np.random.default_rng(0)
    buf = FrameReplayBuffer(1000, (9, 8, 8), 3, (2,))
    naive = _fill(buf, rng, [5, 1, 2, 7], terminated_last=True)
    assert len(buf) == len(naive) == 15
    batch = buf.gather(np.arange(len(naive)))
    for i, (obs, action, reward, next_obs, not_done) in enumerate(naive):
        assert np.array_equal(batch.obs[i], obs), i
        assert np.array_equal(batch.next_obs[i], next_obs), i
        assert np.allclose(batch.action[i], action) and np.isclose(batch.reward[i, 0], reward)
        assert batch.not_done[i, 0] == not_done


def test_ring_wraps_and_never_returns_overwritten_frames():
    rng = np.random.default_rng(1)
    buf = FrameReplayBuffer(20, (9, 8, 8), 3, (2,), frame_capacity=24)
    naive = _fill(buf, rng, [6] * 10)
    assert len(buf) <= 20
    first = buf.transitions_written - len(buf)
    batch = buf.gather(np.arange(first, buf.transitions_written))
    for j, i in enumerate(range(first, buf.transitions_written)):
        assert np.array_equal(batch.obs[j], naive[i][0]) and np.array_equal(batch.next_obs[j], naive[i][3])
    sampled = buf.sample_indices(500, rng)
    assert sampled.min() >= first and sampled.max() < buf.transitions_written


def test_memory_per_transition_is_one_frame_plus_scalars():
    buf = FrameReplayBuffer(10_000, (9, 100, 100), 3, (6,))
    per_transition = buf.nbytes() / buf.capacity
    assert per_transition <= 32 * 1024
    separate = 2 * 9 * 100 * 100
    assert separate / per_transition >= 5


def test_save_and_load_round_trip(tmp_path):
    rng = np.random.default_rng(2)
    buf = FrameReplayBuffer(30, (6, 8, 8), 2, (3,))
    _fill(buf, rng, [12, 9, 15], terminated_last=False)
    buf.add_reset(rng.integers(0, 256, (6, 8, 8), dtype=np.uint8))  # open episode survives too
    buf.save(tmp_path / "replay.npz")
    loaded = FrameReplayBuffer.load(tmp_path / "replay.npz")
    idx = np.arange(buf.transitions_written - len(buf), buf.transitions_written)
    for a, b in zip(buf.gather(idx), loaded.gather(idx), strict=True):
        assert np.array_equal(a, b)
    assert len(loaded) == len(buf)
    loaded.add(np.zeros(3, np.float32), 0.0, rng.integers(0, 256, (6, 8, 8), dtype=np.uint8), False, False)


def test_bad_input_is_refused():
    buf = FrameReplayBuffer(10, (9, 8, 8), 3, (2,))
    with pytest.raises(RuntimeError, match="add_reset"):
        buf.add(np.zeros(2), 0.0, np.zeros((9, 8, 8), np.uint8), False, False)
    buf.add_reset(np.zeros((9, 8, 8), np.uint8))
    with pytest.raises(ValueError, match="finite"):
        buf.add(np.array([np.nan, 0.0]), 0.0, np.zeros((9, 8, 8), np.uint8), False, False)
    with pytest.raises(ValueError, match="uint8"):
        buf.add(np.zeros(2), 0.0, np.zeros((9, 8, 4), np.uint8), False, False)
    with pytest.raises(RuntimeError, match="empty"):
        FrameReplayBuffer(10, (9, 8, 8), 3, (2,)).sample(4, np.random.default_rng())


def test_corrupt_file_gives_a_clear_error(tmp_path):
    path = tmp_path / "replay.npz"
    path.write_bytes(b"not a buffer")
    with pytest.raises(ValueError, match="not a readable replay buffer"):
        FrameReplayBuffer.load(path)
