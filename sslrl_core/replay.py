"""Replay that stores every rendered frame once and rebuilds frame stacks by index.

An observation is a stack of ``frame_stack`` frames of ``frame_channels`` channels (uint8, channels first).
Only the newest frame of each observation is written; the stacks of s_t and s_{t+1} are rebuilt from the
frame ring at sample time (k + 1 frame reads per sample), clamped at the episode's first frame exactly as
the environment pads a fresh episode. Frames and transitions live in two rings; a transition whose oldest
frame has been overwritten is no longer sampled.

Where the frames live is behind three small hooks (``_store_frames``, ``_read_frames``, ``_gather_frames``):
this class keeps them in host memory, ``sslrl_core.device_replay`` on an accelerator or gathers them into
pinned memory. ``before_write``, when set, runs before every write (a prefetcher waits there for its gather).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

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
        channels, height, width = obs_shape
        if capacity < 1:
            raise ValueError("replay capacity must be >= 1")
        if frame_stack < 1 or channels % frame_stack:
            raise ValueError(f"observation with {channels} channels cannot hold {frame_stack} stacked frames")
        self.capacity = capacity
        self.obs_shape = tuple(obs_shape)
        self.frame_stack = frame_stack
        self.frame_channels = channels // frame_stack
        self.action_shape = tuple(action_shape)
        self.frame_capacity = frame_capacity or self.default_frame_capacity(capacity, frame_stack)
        self.frame_shape = (self.frame_channels, height, width)
        self._frames = self._allocate_frames()
        self._obs_frame = np.zeros(capacity, dtype=np.int64)
        self._ep_start = np.zeros(capacity, dtype=np.int64)
        self._action = np.zeros((capacity, *action_shape), dtype=np.float32)
        self._reward = np.zeros(capacity, dtype=np.float32)
        self._not_done = np.zeros(capacity, dtype=np.float32)
        self._frames_written = 0
        self._transitions_written = 0
        self._first_valid = 0
        self._episode_start: int | None = None
        self.before_write: Callable[[], None] | None = None

    @staticmethod
    def default_frame_capacity(capacity: int, frame_stack: int) -> int:
        # Each episode needs one extra frame (its first) and the stack reaches k - 1 frames back: a 2 %
        # margin keeps `capacity` transitions of episodes of 50+ steps.
        return capacity + capacity // 50 + frame_stack + 1

    # --- frame storage (overridden where the frames live elsewhere) ---------------------------------------
    def _allocate_frames(self) -> Any:
        return np.zeros((self.frame_capacity, *self.frame_shape), dtype=np.uint8)

    def _store_frames(self, slots: Any, frames: np.ndarray) -> None:
        self._frames[slots] = frames

    def _read_frames(self, slots: np.ndarray) -> np.ndarray:
        """Host copy of the frames at ``slots`` (for saving)."""
        return self._frames[slots]

    def _gather_frames(self, frame_slots: np.ndarray) -> Any:
        """(B, k + 1) ring slots -> (B, k + 1, C, H, W) frames."""
        return self._frames[frame_slots]

    def _frames_nbytes(self) -> int:
        return self._frames.nbytes

    # --- writing -------------------------------------------------------------------------------------
    def _check_obs(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.shape != self.obs_shape or obs.dtype != np.uint8:
            raise ValueError(f"observation must be uint8 {self.obs_shape}, got {obs.dtype} {obs.shape}")
        return obs

    def _write_frame(self, obs: np.ndarray) -> int:
        if self.before_write is not None:
            self.before_write()
        index = self._frames_written
        self._store_frames(index % self.frame_capacity, obs[-self.frame_channels:])
        self._frames_written += 1
        return index

    def add_reset(self, obs: np.ndarray) -> None:
        """Start an episode with its first observation."""
        self._episode_start = self._write_frame(self._check_obs(obs))
        self._advance_valid()

    def add(self, action: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool, truncated: bool) -> None:
        if self._episode_start is None:
            raise RuntimeError("call add_reset(obs) at the start of every episode before add()")
        action = np.asarray(action, dtype=np.float32)
        if action.shape != self.action_shape or not np.all(np.isfinite(action)):
            raise ValueError(f"action must be finite with shape {self.action_shape}, got {action}")
        if not np.isfinite(reward):
            raise ValueError(f"reward must be finite, got {reward}")
        obs_frame = self._frames_written - 1
        self._write_frame(self._check_obs(next_obs))
        slot = self._transitions_written % self.capacity
        self._obs_frame[slot] = obs_frame
        self._ep_start[slot] = self._episode_start
        self._action[slot] = action
        self._reward[slot] = reward
        self._not_done[slot] = 0.0 if terminated else 1.0
        self._transitions_written += 1
        if terminated or truncated:
            self._episode_start = None
        self._advance_valid()

    def _oldest_frame(self, t: int) -> int:
        slot = t % self.capacity
        return max(int(self._obs_frame[slot]) - self.frame_stack + 1, int(self._ep_start[slot]))

    def _advance_valid(self) -> None:
        self._first_valid = max(self._first_valid, self._transitions_written - self.capacity)
        oldest_kept = self._frames_written - self.frame_capacity
        while self._first_valid < self._transitions_written and self._oldest_frame(self._first_valid) < oldest_kept:
            self._first_valid += 1

    # --- reading -------------------------------------------------------------------------------------
    def __len__(self) -> int:
        return self._transitions_written - self._first_valid

    @property
    def transitions_written(self) -> int:
        return self._transitions_written

    def nbytes(self) -> int:
        return self._frames_nbytes() + sum(a.nbytes for a in (self._obs_frame, self._ep_start, self._action,
                                                              self._reward, self._not_done))

    def sample_indices(self, batch_size: int, rng: np.random.Generator) -> np.ndarray:
        if len(self) == 0:
            raise RuntimeError("cannot sample from an empty replay buffer")
        return rng.integers(self._first_valid, self._transitions_written, size=batch_size)

    def stack_slots(self, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Transition slots (B,) and frame-ring slots (B, k + 1) of s_t's and s_{t+1}'s stacks."""
        slots = indices % self.capacity
        k = self.frame_stack
        offsets = np.arange(-k + 1, 2)
        frame_idx = self._obs_frame[slots][:, None] + offsets[None, :]
        frame_idx = np.maximum(frame_idx, self._ep_start[slots][:, None])
        return slots, frame_idx % self.frame_capacity

    def gather(self, indices: np.ndarray) -> Batch:
        """Batch for global transition indices (as drawn by ``sample_indices``)."""
        slots, frame_slots = self.stack_slots(indices)
        frames = self._gather_frames(frame_slots)  # (B, k + 1, C, H, W)
        k = self.frame_stack
        b, _, c, h, w = frames.shape
        obs = frames[:, :k].reshape(b, k * c, h, w)
        next_obs = frames[:, 1:].reshape(b, k * c, h, w)
        return Batch(obs, self._action[slots], self._reward[slots, None], next_obs, self._not_done[slots, None])

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        return self.gather(self.sample_indices(batch_size, rng))

    # --- persistence ---------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """Write atomically (tmp file + rename) so a kill mid-save keeps the previous file."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        first_frame = max(0, self._frames_written - self.frame_capacity)
        frame_slots = np.arange(first_frame, self._frames_written) % self.frame_capacity
        first_t = max(0, self._transitions_written - self.capacity)
        t_slots = np.arange(first_t, self._transitions_written) % self.capacity
        with open(tmp, "wb") as fh:
            np.savez(
                fh, version=_FORMAT_VERSION, obs_shape=np.array(self.obs_shape), frame_stack=self.frame_stack,
                action_shape=np.array(self.action_shape), capacity=self.capacity,
                frame_capacity=self.frame_capacity, frames_written=self._frames_written,
                transitions_written=self._transitions_written, first_valid=self._first_valid,
                episode_start=-1 if self._episode_start is None else self._episode_start,
                frames=self._read_frames(frame_slots), obs_frame=self._obs_frame[t_slots],
                ep_start=self._ep_start[t_slots], action=self._action[t_slots], reward=self._reward[t_slots],
                not_done=self._not_done[t_slots],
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
            buf = cls(int(data["capacity"]), tuple(int(v) for v in data["obs_shape"]), int(data["frame_stack"]),
                      tuple(int(v) for v in data["action_shape"]), int(data["frame_capacity"]))
            buf._frames_written = int(data["frames_written"])
            buf._transitions_written = int(data["transitions_written"])
            buf._first_valid = int(data["first_valid"])
            start = int(data["episode_start"])
            buf._episode_start = None if start < 0 else start
            first_frame = max(0, buf._frames_written - buf.frame_capacity)
            buf._store_frames(np.arange(first_frame, buf._frames_written) % buf.frame_capacity, data["frames"])
            first_t = max(0, buf._transitions_written - buf.capacity)
            t_slots = np.arange(first_t, buf._transitions_written) % buf.capacity
            for name in ("obs_frame", "ep_start", "action", "reward", "not_done"):
                getattr(buf, f"_{name}")[t_slots] = data[name]
        return buf
