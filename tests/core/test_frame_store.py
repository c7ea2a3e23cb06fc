"""The frame ring under both replay buffers: writes, wrap-around, stacks at episode starts, files, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from sslrl_core.device_replay import DeviceFrameReplay, DeviceFrameStore
from sslrl_core.frame_store import FILE_KEYS, FrameStore
from sslrl_core.rainbow.replay import PrioritizedFrameReplay
from sslrl_core.replay import FrameReplayBuffer


def _obs(value: int, k: int = 3, c: int = 2, s: int = 4) -> np.ndarray:
    """An observation whose newest frame is filled with ``value`` (older frames hold junk the store must drop)."""
    obs = np.full((k * c, s, s), 255, np.uint8)
    obs[-c:] = value
    return obs


def _values(frames: np.ndarray) -> list[int]:
    """(k * C, H, W) stack -> the fill value of each of its k frames."""
    return [int(f[0, 0, 0]) for f in frames.reshape(3, 2, 4, 4)]


def test_stacks_clamp_at_the_episode_start_and_reach_back_within_it():
    store = FrameStore((6, 4, 4), 3, 16)
    first = store.start_episode(_obs(10))
    newest = [store.write(_obs(11 + i)) for i in range(4)]  # frames 1..4 of the episode
    assert store.episode_start == first == 0 and store.written == 5
    stacks = store.stack(np.array([first, newest[0], newest[3]]), np.full(3, first))
    assert [_values(s) for s in stacks] == [[10, 10, 10], [10, 10, 11], [12, 13, 14]]
    store.end_episode()
    second = store.start_episode(_obs(50))  # a new episode never reaches back into the last one
    store.write(_obs(51))
    assert [_values(s) for s in store.stack(np.array([second, second + 1]), np.full(2, second))] == [
        [50, 50, 50], [50, 50, 51]]
    # obs and next obs in one read: k + extra slots
    assert store.stack_slots(np.array([second]), np.array([second]), extra=1).tolist() == [[5, 5, 5, 6]]


def test_ring_wraps_and_reports_which_stacks_it_still_holds():
    store = FrameStore((6, 4, 4), 3, 8)
    store.start_episode(_obs(0))
    for i in range(1, 12):
        store.write(_obs(i))
    assert store.written == 12 and store.oldest_kept == 4
    assert store.live_slots().tolist() == [4, 5, 6, 7, 0, 1, 2, 3]  # frames 4..11, oldest first
    assert _values(store.stack(np.array([11]), np.array([0]))[0]) == [9, 10, 11]
    assert store.holds_stack(6, 0) and not store.holds_stack(5, 0)  # frame 3 is gone
    assert store.holds_stack(4, 4)  # clamped at a start that is still held


def test_file_entries_round_trip_and_copy_between_stores():
    store = FrameStore((6, 4, 4), 3, 8)
    store.start_episode(_obs(1))
    for i in range(2, 11):
        store.write(_obs(i))
    entries = store.file_entries()
    assert tuple(entries) == FILE_KEYS
    assert FrameStore.geometry(entries) == ((6, 4, 4), 3, 8)
    back = FrameStore(*FrameStore.geometry(entries))
    back.restore(entries)
    assert back.written == store.written and back.episode_start == store.episode_start == 0
    idx = np.arange(store.oldest_kept + 2, store.written)
    assert np.array_equal(back.stack(idx, np.zeros_like(idx)), store.stack(idx, np.zeros_like(idx)))
    device = DeviceFrameStore((6, 4, 4), 3, 8, device="cpu")
    device.copy_from(store)
    assert np.array_equal(device.stack(idx, np.zeros_like(idx)).numpy(), store.stack(idx, np.zeros_like(idx)))
    torn = dict(entries, frames=entries["frames"][:-1])
    with pytest.raises(ValueError, match="holds 7 frames"):
        FrameStore((6, 4, 4), 3, 8).restore(torn)


@pytest.mark.parametrize("obs, message", [
    (np.zeros((6, 4, 5), np.uint8), r"observation must be uint8 \(6, 4, 4\), got uint8 \(6, 4, 5\)"),
    (np.zeros((6, 4, 4), np.float32), r"observation must be uint8 \(6, 4, 4\), got float32 \(6, 4, 4\)"),
])
def test_a_bad_observation_is_one_line_and_writes_nothing(obs, message):
    store = FrameStore((6, 4, 4), 3, 8)
    calls = []
    store.before_write = lambda: calls.append(1)
    with pytest.raises(ValueError, match=message) as info:
        store.start_episode(obs)
    assert "\n" not in str(info.value)
    assert store.written == 0 and store.episode_start is None and not calls


@pytest.mark.parametrize("args, message", [
    (((6, 4), 3, 8), r"must be \(channels, height, width\), got \(6, 4\)"),
    (((7, 4, 4), 3, 8), "7 channels cannot hold 3 stacked frames"),
    (((6, 4, 4), 3, 3), "a frame ring of 3 frames cannot hold one transition"),
])
def test_a_bad_geometry_is_refused_in_one_line(args, message):
    with pytest.raises(ValueError, match=message):
        FrameStore(*args)


def test_both_buffers_and_the_device_buffer_keep_their_frames_in_one_store():
    uniform = FrameReplayBuffer(10, (6, 4, 4), 3, (2,))
    prioritised = PrioritizedFrameReplay(10, (6, 4, 4), 3, 1, 0.5)
    device = DeviceFrameReplay(10, (6, 4, 4), 3, (2,), device="cpu")
    assert type(uniform.frames) is type(prioritised.frames) is FrameStore
    assert isinstance(device.frames, DeviceFrameStore)
    for buf in (uniform, prioritised, device):
        buf.add_reset(_obs(7))
        action = 1 if buf is prioritised else np.zeros(2, np.float32)
        buf.add(action, 0.5, _obs(8), False, False)
        assert buf.frames.written == 2 and buf.frames.episode_start == 0
        assert buf.nbytes() > buf.frames.nbytes() > 0
        with pytest.raises(ValueError, match=r"observation must be uint8 \(6, 4, 4\)"):
            buf.add(action, 0.5, _obs(9)[:, :2], False, False)
        assert buf.frames.written == 2 and buf.transitions_written == 1  # the bad write stored nothing
    # the same frames give the same stacks in every buffer
    stacks = [np.asarray(b.gather(np.array([0])).obs) for b in (uniform, prioritised)] + [
        device.gather(np.array([0])).obs.numpy()]
    assert all(np.array_equal(stacks[0], s) for s in stacks[1:])
    assert _values(stacks[0][0]) == [7, 7, 7]
