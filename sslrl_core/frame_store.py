"""The ring of single frames under both replay buffers (SAC's uniform one and Rainbow's prioritised one).

An observation is a stack of ``frame_stack`` frames of ``frame_channels`` channels (uint8, channels first). The
store keeps only the newest frame of each observation it is given, numbered by a running count (``written``);
a stack is rebuilt from frame numbers, clamped at its episode's first frame exactly as the environment pads a
fresh episode. A buffer keeps, per transition, the number of its observation's newest frame and of its
episode's first frame; ``holds_stack`` says whether every frame of that stack is still in the ring.

Where the frames live is behind four small hooks (``allocate``, ``put``, ``read``, ``gather``): this class keeps
them in host memory, ``sslrl_core.device_replay.DeviceFrameStore`` on an accelerator. ``before_write``, when
set, runs before every write (a prefetcher waits there for its gather in flight).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

FILE_KEYS = ("obs_shape", "frame_stack", "frame_capacity", "frames_written", "episode_start", "frames")
"""The store's entries in a replay file (the same names in both buffers' files)."""


class FrameStore:
    def __init__(self, obs_shape: tuple[int, int, int], frame_stack: int, capacity: int) -> None:
        if len(obs_shape) != 3:
            raise ValueError(f"observation shape must be (channels, height, width), got {tuple(obs_shape)}")
        channels, height, width = (int(v) for v in obs_shape)
        if frame_stack < 1 or channels % frame_stack:
            raise ValueError(f"observation with {channels} channels cannot hold {frame_stack} stacked frames")
        if capacity < frame_stack + 1:
            raise ValueError(f"a frame ring of {capacity} frames cannot hold one transition of {frame_stack}-frame "
                             f"stacks (it needs >= {frame_stack + 1})")
        self.obs_shape = (channels, height, width)
        self.frame_stack = frame_stack
        self.frame_channels = channels // frame_stack
        self.frame_shape = (self.frame_channels, height, width)
        self.capacity = capacity
        self.ring = self.allocate()
        self.written = 0
        """Frames written so far; frame number ``i`` lives in ring slot ``i % capacity``."""
        self.episode_start: int | None = None
        """Frame number of the open episode's first frame (None between episodes)."""
        self.before_write: Callable[[], None] | None = None

    # --- where the frames live (overridden for an accelerator) ---------------------------------------
    def allocate(self) -> Any:
        return np.zeros((self.capacity, *self.frame_shape), dtype=np.uint8)

    def put(self, slots: Any, frames: np.ndarray) -> None:
        self.ring[slots] = frames

    def read(self, slots: np.ndarray) -> np.ndarray:
        """Host copy of the frames at ring ``slots`` (for saving)."""
        return self.ring[slots]

    def gather(self, slots: np.ndarray) -> Any:
        """Ring slots of any shape S -> frames of shape (*S, C, H, W)."""
        return self.ring[slots]

    def nbytes(self) -> int:
        return self.ring.nbytes

    # --- writing -------------------------------------------------------------------------------------
    def check(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.shape != self.obs_shape or obs.dtype != np.uint8:
            raise ValueError(f"observation must be uint8 {self.obs_shape}, got {obs.dtype} {obs.shape}")
        return obs

    def write(self, obs: np.ndarray) -> int:
        """Store the newest frame of observation ``obs``; returns its frame number."""
        obs = self.check(obs)
        if self.before_write is not None:
            self.before_write()
        index = self.written
        self.put(index % self.capacity, obs[-self.frame_channels:])
        self.written += 1
        return index

    def start_episode(self, obs: np.ndarray) -> int:
        """Write an episode's first observation; later stacks of the episode are clamped at it."""
        self.episode_start = self.write(obs)
        return self.episode_start

    def end_episode(self) -> None:
        self.episode_start = None

    # --- stacks --------------------------------------------------------------------------------------
    @property
    def oldest_kept(self) -> int:
        """Number of the oldest frame still in the ring (negative while the ring has not wrapped)."""
        return self.written - self.capacity

    def holds_stack(self, newest: int, episode_start: int) -> bool:
        """Whether every frame of the stack ending at frame ``newest`` is still in the ring."""
        return max(newest - self.frame_stack + 1, episode_start) >= self.oldest_kept

    def stack_slots(self, newest: np.ndarray, episode_start: np.ndarray, extra: int = 0) -> np.ndarray:
        """(B,) newest frame numbers and their episodes' first frames -> (B, k + extra) ring slots of frames
        newest - k + 1 ... newest + extra, each clamped at its episode's first frame."""
        offsets = np.arange(-self.frame_stack + 1, extra + 1)
        frame_idx = np.maximum(newest[:, None] + offsets[None, :], episode_start[:, None])
        return frame_idx % self.capacity

    def stack(self, newest: np.ndarray, episode_start: np.ndarray) -> Any:
        """(B, k * C, H, W) observations whose newest frames are ``newest``."""
        frames = self.gather(self.stack_slots(newest, episode_start))  # (B, k, C, H, W)
        b, k, c, h, w = frames.shape
        return frames.reshape(b, k * c, h, w)

    # --- persistence ---------------------------------------------------------------------------------
    def live_slots(self) -> np.ndarray:
        """Ring slots of the frames still held, oldest first."""
        return np.arange(max(0, self.oldest_kept), self.written) % self.capacity

    def file_entries(self) -> dict[str, Any]:
        """The store's entries of a replay file (``FILE_KEYS``): its geometry, counters and live frames."""
        return {"obs_shape": np.array(self.obs_shape), "frame_stack": self.frame_stack,
                "frame_capacity": self.capacity, "frames_written": self.written,
                "episode_start": -1 if self.episode_start is None else self.episode_start,
                "frames": self.read(self.live_slots())}

    @staticmethod
    def geometry(data: Any) -> tuple[tuple[int, int, int], int, int]:
        """(obs_shape, frame_stack, frame_capacity) of a replay file's entries."""
        return tuple(int(v) for v in data["obs_shape"]), int(data["frame_stack"]), int(data["frame_capacity"])

    def restore(self, data: Any) -> None:
        """Counters and frames from a replay file's entries (this store has the file's geometry)."""
        self.written = int(data["frames_written"])
        start = int(data["episode_start"])
        self.episode_start = None if start < 0 else start
        slots = self.live_slots()
        frames = np.asarray(data["frames"])
        if frames.shape != (len(slots), *self.frame_shape):
            raise ValueError(f"replay file holds {frames.shape[0]} frames of {frames.shape[1:]}, its counters say "
                             f"{len(slots)} of {self.frame_shape}")
        self.put(slots, frames)

    def copy_from(self, other: FrameStore) -> None:
        """Counters and live frames of ``other`` (same geometry, e.g. a loaded store onto an accelerator)."""
        self.written, self.episode_start = other.written, other.episode_start
        slots = other.live_slots()
        if len(slots):
            self.put(slots, other.read(slots))
