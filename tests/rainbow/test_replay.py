"""Sum tree, prioritised sampling and importance weights, n-step windows and episode boundaries, persistence."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sslrl_core.rainbow.nstep import bootstrap_discount, discounted_return, window_steps
from sslrl_core.rainbow.replay import PrioritizedFrameReplay
from sslrl_core.rainbow.segment_tree import SumTree

SHAPE = (2, 3, 3)  # 2 stacked frames of one 3x3 channel: tiny, and every frame is identified by its value


def frame_obs(values: list[int]) -> np.ndarray:
    return np.stack([np.full((3, 3), v, np.uint8) for v in values])


def fill(buf: PrioritizedFrameReplay, episodes: list[list[tuple[float, bool, bool]]], start: int = 0) -> int:
    """Write episodes of (reward, terminated, truncated); frame values count up from ``start`` (action = its value)."""
    value = start
    for episode in episodes:
        stack = [value, value]
        buf.add_reset(frame_obs(stack))
        for reward, terminated, truncated in episode:
            value += 1
            stack = [stack[-1], value]
            buf.add(value % 7, reward, frame_obs(stack), terminated, truncated)
        value += 1
    return value


def test_sum_tree_totals_and_finds_prefix_sums():
    tree = SumTree(5)
    tree.update(np.arange(5), np.array([1.0, 0.0, 2.0, 3.0, 4.0]))
    assert tree.total() == pytest.approx(10.0)
    found = tree.find(np.array([0.0, 0.99, 1.0, 2.99, 3.0, 5.99, 6.0, 9.999, 10.0]))
    assert found.tolist() == [0, 0, 2, 2, 3, 3, 4, 4, 4]  # never the zero-priority leaf 1
    tree.update(np.array([4]), np.array([0.0]))
    assert tree.total() == pytest.approx(6.0) and tree.find(np.array([5.999]))[0] == 3


def test_sampling_frequencies_follow_priority_to_the_omega_and_weights_are_normalised():
    omega, beta = 0.5, 0.4
    buf = PrioritizedFrameReplay(16, SHAPE, 2, n_step=1, priority_exponent=omega)
    fill(buf, [[(0.0, False, False)] * 8 + [(0.0, True, False)]])
    assert len(buf) == 9
    losses = np.array([1.0, 4.0, 9.0, 16.0, 0.25, 1.0, 2.0, 3.0, 5.0])
    buf.update_priorities(np.arange(9), losses)
    expected = (losses + 1e-6) ** omega / ((losses + 1e-6) ** omega).sum()
    np.testing.assert_allclose(buf.probabilities(np.arange(9)), expected, rtol=1e-12)

    rng = np.random.default_rng(0)
    counts = np.zeros(9)
    for _ in range(2000):
        batch = buf.sample(16, rng, beta)
        counts += np.bincount(batch.indices, minlength=9)
        probs = expected[batch.indices]
        w = (9 * probs) ** -beta
        np.testing.assert_allclose(batch.weights, w / w.max(), rtol=1e-5)
    frequencies = counts / counts.sum()
    np.testing.assert_allclose(frequencies, expected, atol=0.005)


def test_n_step_windows_stop_at_episode_ends_and_wait_for_their_future():
    n = 3
    buf = PrioritizedFrameReplay(32, SHAPE, 2, n_step=n, priority_exponent=0.5)
    # Episode A (frames 0..4): terminates after 4 steps. Episode B (frames 5..8): truncated after 3 steps.
    # Episode C (frames 9..): still running after 4 steps.
    end = fill(buf, [[(1.0, False, False), (2.0, False, False), (3.0, False, False), (4.0, True, False)],
                     [(10.0, False, False), (20.0, False, False), (30.0, False, True)]])
    buf.add_reset(frame_obs([end, end]))
    for i in range(4):
        buf.add(0, 100.0 + i, frame_obs([end + i, end + i + 1]), False, False)
    # 4 + 3 transitions closed, and the open episode's first 4 - (n - 1) = 2 windows are complete.
    assert buf.transitions_written == 11 and len(buf) == 9

    batch = buf.gather(np.arange(9))
    assert batch.steps.tolist() == [3, 3, 2, 1, 3, 2, 1, 3, 3]
    np.testing.assert_array_equal(batch.rewards[0], [1, 2, 3])
    np.testing.assert_array_equal(batch.rewards[2], [3, 4, 0])  # masked past the terminal
    np.testing.assert_array_equal(batch.rewards[5], [20, 30, 0])
    assert batch.terminal.tolist() == [0, 1, 1, 1, 0, 0, 0, 0, 0]  # truncation bootstraps
    # Stacks rebuilt by index: s_0 repeats the first frame; s_{t+m} is the frame m steps later.
    np.testing.assert_array_equal(batch.obs[0, :, 0, 0], [0, 0])
    np.testing.assert_array_equal(batch.next_obs[0, :, 0, 0], [2, 3])
    np.testing.assert_array_equal(batch.next_obs[3, :, 0, 0], [3, 4])  # the terminal step's next state
    np.testing.assert_array_equal(batch.obs[4, :, 0, 0], [5, 5])  # episode B starts clean
    np.testing.assert_array_equal(batch.next_obs[6, :, 0, 0], [7, 8])
    with pytest.raises(IndexError, match="sampleable"):
        buf.gather(np.array([9]))  # its window needs one more step

    steps = torch.as_tensor(batch.steps)
    returns = discounted_return(torch.as_tensor(batch.rewards), 0.5)
    torch.testing.assert_close(returns[:3], torch.tensor([1 + 1 + 0.75, 2 + 1.5 + 1, 3 + 2.0]))
    boot = bootstrap_discount(steps, torch.as_tensor(batch.terminal), 0.5)
    torch.testing.assert_close(boot[[0, 2, 5]], torch.tensor([0.125, 0.0, 0.25]))
    assert window_steps(np.array([[False, False, False], [False, True, True]])).tolist() == [3, 2]


def test_abandoned_episode_is_closed_at_the_next_reset():
    buf = PrioritizedFrameReplay(16, SHAPE, 2, n_step=4, priority_exponent=0.5)
    buf.add_reset(frame_obs([0, 0]))
    buf.add(1, 1.0, frame_obs([0, 1]), False, False)
    buf.add(1, 1.0, frame_obs([1, 2]), False, False)
    assert len(buf) == 0
    fill(buf, [[(5.0, False, False)] * 4], start=10)
    batch = buf.gather(np.array([0, 1]))
    assert batch.steps.tolist() == [2, 1] and batch.rewards[0].tolist() == [1, 1, 0, 0]


def test_overwritten_transitions_leave_the_tree():
    buf = PrioritizedFrameReplay(5, SHAPE, 2, n_step=2, priority_exponent=0.5)
    fill(buf, [[(1.0, False, False)] * 11 + [(1.0, True, False)]])
    assert len(buf) == 5 and buf.transitions_written == 12
    assert buf.tree.total() == pytest.approx(5.0)  # five live transitions at the initial priority 1
    batch = buf.sample(64, np.random.default_rng(0), 1.0)
    assert batch.indices.min() >= 7 and batch.indices.max() <= 11
    np.testing.assert_array_equal(batch.obs[:, 1, 0, 0], batch.indices)  # the right frames for each index


def test_save_and_load_round_trip(tmp_path):
    buf = PrioritizedFrameReplay(8, SHAPE, 2, n_step=2, priority_exponent=0.5)
    fill(buf, [[(1.0, False, False)] * 5 + [(2.0, True, False)], [(3.0, False, False)] * 3])
    buf.update_priorities(np.array([2, 3]), np.array([4.0, 9.0]))
    buf.save(tmp_path / "replay.npz")
    loaded = PrioritizedFrameReplay.load(tmp_path / "replay.npz")
    assert len(loaded) == len(buf) and loaded.transitions_written == buf.transitions_written
    a = buf.sample(6, np.random.default_rng(3), 0.5)
    b = loaded.sample(6, np.random.default_rng(3), 0.5)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    for target in (buf, loaded):  # both continue identically
        target.add_reset(frame_obs([50, 50]))
        target.add(3, 1.0, frame_obs([50, 51]), True, False)
    np.testing.assert_array_equal(buf.tree.nodes, loaded.tree.nodes)


def test_bad_inputs_are_refused():
    buf = PrioritizedFrameReplay(8, SHAPE, 2, n_step=2, priority_exponent=0.5)
    with pytest.raises(RuntimeError, match="add_reset"):
        buf.add(0, 0.0, frame_obs([0, 0]), False, False)
    buf.add_reset(frame_obs([0, 0]))
    with pytest.raises(ValueError, match="integer"):
        buf.add(0.5, 0.0, frame_obs([0, 1]), False, False)
    with pytest.raises(ValueError, match="uint8"):
        buf.add(0, 0.0, np.zeros((2, 4, 4), np.uint8), False, False)
    with pytest.raises(RuntimeError, match="no complete"):
        buf.sample(4, np.random.default_rng(0), 0.4)
