"""Replay that stores every rendered frame once and rebuilds frame stacks by index.

An observation is a stack of ``frame_stack`` frames of ``frame_channels`` channels (uint8, channels first).
Only the newest frame of each observation is written, to a ``sslrl_core.frame_store.FrameStore``; the stacks of
s_t and s_{t+1} are rebuilt from it at sample time (k + 1 frame reads per sample), clamped at the episode's first
frame exactly as the environment pads a fresh episode. Frames and transitions live in two rings; a transition
whose oldest frame has been overwritten is no longer sampled.

Where the frames live is the store's business: ``_make_frame_store`` gives the host one here,
``sslrl_core.device_replay`` one on an accelerator. ``before_write``, when set, runs before every write (a
prefetcher waits there for its gather).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from sslrl_core.frame_store import FrameStore

_FORMAT_VERSION = 1


class Batch(NamedTuple):
    """A sampled batch: numpy arrays here, device tensors from ``sslrl_core.device_replay``.

    ``not_done`` is 0 only for true terminations: time limits bootstrap.
    """

    obs: Any
    action: Any
    reward: Any
    next_obs: Any
    not_done: Any


class FrameReplayBuffer:
    def __init__(self, capacity: int, obs_shape: tuple[int, int, int], frame_stack: int,
                 action_shape: tuple[int, ...], frame_capacity: int | None = None) -> None:
        if capacity < 1:
            raise ValueError("replay capacity must be >= 1")
        self.capacity = capacity
        self.action_shape = tuple(action_shape)
        self.frames = self._make_frame_store(tuple(obs_shape), frame_stack,
                                             frame_capacity or self.default_frame_capacity(capacity, frame_stack))
        self.obs_shape = self.frames.obs_shape
        self.frame_stack = frame_stack
        self.frame_channels = self.frames.frame_channels
        self.frame_shape = self.frames.frame_shape
        self.frame_capacity = self.frames.capacity
        self._obs_frame = np.zeros(capacity, dtype=np.int64)
        self._ep_start = np.zeros(capacity, dtype=np.int64)
        self._action = np.zeros((capacity, *action_shape), dtype=np.float32)
        self._reward = np.zeros(capacity, dtype=np.float32)
        self._not_done = np.zeros(capacity, dtype=np.float32)
        self._transitions_written = 0
        self._first_valid = 0

    @staticmethod
    def default_frame_capacity(capacity: int, frame_stack: int) -> int:
        # Each episode needs one extra frame (its first) and the stack reaches k - 1 frames back: a 2 %
        # margin keeps `capacity` transitions of episodes of 50+ steps.
        return capacity + capacity // 50 + frame_stack + 1

    def _make_frame_store(self, obs_shape: tuple[int, int, int], frame_stack: int, frame_capacity: int) -> FrameStore:
        """The frame ring (overridden where the frames live elsewhere)."""
        return FrameStore(obs_shape, frame_stack, frame_capacity)

    @property
    def before_write(self) -> Callable[[], None] | None:
        return self.frames.before_write

    @before_write.setter
    def before_write(self, hook: Callable[[], None] | None) -> None:
        self.frames.before_write = hook

    # --- writing -------------------------------------------------------------------------------------
    def add_reset(self, obs: np.ndarray) -> None:
        """Start an episode with its first observation."""
        self.frames.start_episode(obs)
        self._advance_valid()

    def add(self, action: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool, truncated: bool) -> None:
        if self.frames.episode_start is None:
            raise RuntimeError("call add_reset(obs) at the start of every episode before add()")
        action = np.asarray(action, dtype=np.float32)
        if action.shape != self.action_shape or not np.all(np.isfinite(action)):
            raise ValueError(f"action must be finite with shape {self.action_shape}, got {action}")
        if not np.isfinite(reward):
            raise ValueError(f"reward must be finite, got {reward}")
        obs_frame = self.frames.written - 1
        self.frames.write(next_obs)
        slot = self._transitions_written % self.capacity
        self._obs_frame[slot] = obs_frame
        self._ep_start[slot] = self.frames.episode_start
        self._action[slot] = action
        self._reward[slot] = reward
        self._not_done[slot] = 0.0 if terminated else 1.0
        self._transitions_written += 1
        if terminated or truncated:
            self.frames.end_episode()
        self._advance_valid()

    def _holds(self, t: int) -> bool:
        slot = t % self.capacity
        return self.frames.holds_stack(int(self._obs_frame[slot]), int(self._ep_start[slot]))

    def _advance_valid(self) -> None:
        self._first_valid = max(self._first_valid, self._transitions_written - self.capacity)
        while self._first_valid < self._transitions_written and not self._holds(self._first_valid):
            self._first_valid += 1

    # --- reading -------------------------------------------------------------------------------------
    def __len__(self) -> int:
        return self._transitions_written - self._first_valid

    @property
    def transitions_written(self) -> int:
        return self._transitions_written

    def nbytes(self) -> int:
        return self.frames.nbytes() + sum(a.nbytes for a in (self._obs_frame, self._ep_start, self._action,
                                                             self._reward, self._not_done))

    def sample_indices(self, batch_size: int, rng: np.random.Generator) -> np.ndarray:
        if len(self) == 0:
            raise RuntimeError("cannot sample from an empty replay buffer")
        return rng.integers(self._first_valid, self._transitions_written, size=batch_size)

    def stack_slots(self, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Transition slots (B,) and frame-ring slots (B, k + 1) of s_t's and s_{t+1}'s stacks."""
        slots = indices % self.capacity
        return slots, self.frames.stack_slots(self._obs_frame[slots], self._ep_start[slots], extra=1)

    def gather(self, indices: np.ndarray) -> Batch:
        """Batch for global transition indices (as drawn by ``sample_indices``)."""
        slots, frame_slots = self.stack_slots(indices)
        frames = self.frames.gather(frame_slots)  # (B, k + 1, C, H, W)
        k = self.frame_stack
        b, _, c, h, w = frames.shape
        obs = frames[:, :k].reshape(b, k * c, h, w)
        next_obs = frames[:, 1:].reshape(b, k * c, h, w)
        return Batch(obs, self._action[slots], self._reward[slots, None], next_obs, self._not_done[slots, None])

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        return self.gather(self.sample_indices(batch_size, rng))

    # --- persistence ---------------------------------------------------------------------------------
    def _live_transition_slots(self) -> np.ndarray:
        return np.arange(max(0, self._transitions_written - self.capacity), self._transitions_written) % self.capacity

    def save(self, path: str | os.PathLike) -> None:
        """Write atomically (tmp file + rename) so a kill mid-save keeps the previous file."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        t_slots = self._live_transition_slots()
        with open(tmp, "wb") as fh:
            np.savez(
                fh, version=_FORMAT_VERSION, **self.frames.file_entries(), action_shape=np.array(self.action_shape),
                capacity=self.capacity, transitions_written=self._transitions_written, first_valid=self._first_valid,
                obs_frame=self._obs_frame[t_slots], ep_start=self._ep_start[t_slots], action=self._action[t_slots],
                reward=self._reward[t_slots], not_done=self._not_done[t_slots],
            )
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str | os.PathLike) -> FrameReplayBuffer:
        try:
            data = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path}: not a readable replay buffer file ({exc})") from exc
        with data:
            if int(data["version"]) != _FORMAT_VERSION:
                raise ValueError(f"{path}: replay format version {int(data['version'])}, expected {_FORMAT_VERSION}")
            obs_shape, frame_stack, frame_capacity = FrameStore.geometry(data)
            buf = cls(int(data["capacity"]), obs_shape, frame_stack, tuple(int(v) for v in data["action_shape"]),
                      frame_capacity)
            try:
                buf.frames.restore(data)
            except ValueError as exc:
                raise ValueError(f"{path}: {exc}") from None
            buf._transitions_written = int(data["transitions_written"])
            buf._first_valid = int(data["first_valid"])
            t_slots = buf._live_transition_slots()
            for name in ("obs_frame", "ep_start", "action", "reward", "not_done"):
                getattr(buf, f"_{name}")[t_slots] = data[name]
        return buf
