"""Prioritised n-step replay over single stored frames (Rainbow's memory).

Like ``sslrl_core.replay.FrameReplayBuffer``, only the newest frame of each observation is written (to the same
``sslrl_core.frame_store.FrameStore``) and the stacks of s_t and s_{t+m} are rebuilt by index, clamped at the
episode's first frame. A transition enters the
sum tree, with the highest priority seen so far, only once its n-step window is known (n later transitions
written or its episode ended), and leaves it when its oldest frame or its slot is overwritten, so a sample
is always complete. Sampling is stratified over ``batch_size`` equal slices of the total priority (Kaixhin's
Rainbow); importance weights are (N P(i))^-beta normalised by the batch maximum, as there.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from sslrl_core.frame_store import FrameStore
from sslrl_core.rainbow.nstep import window_mask, window_steps
from sslrl_core.rainbow.segment_tree import SumTree

_FORMAT_VERSION = 1
_PRIORITY_EPS = 1e-6
"""Added to every priority so a transition with zero loss can still be drawn."""


class RainbowBatch(NamedTuple):
    """A sampled batch (numpy). ``rewards`` are raw (unclipped) and zero past each window's end."""

    indices: np.ndarray
    """Global transition indices, for ``update_priorities``."""
    obs: np.ndarray
    action: np.ndarray
    rewards: np.ndarray
    """(B, n) rewards r_t..r_{t+n-1}."""
    steps: np.ndarray
    """(B,) m: transitions in the window (n unless the episode ended first)."""
    next_obs: np.ndarray
    """s_{t+m}."""
    terminal: np.ndarray
    """(B,) 1 when the window ends in a true termination (no bootstrap); time limits bootstrap."""
    weights: np.ndarray
    """(B,) importance-sampling weights."""


class PrioritizedFrameReplay:
    def __init__(self, capacity: int, obs_shape: tuple[int, int, int], frame_stack: int, n_step: int,
                 priority_exponent: float, frame_capacity: int | None = None) -> None:
        if capacity < 1 or n_step < 1:
            raise ValueError(f"replay needs capacity >= 1 and n_step >= 1, got {capacity} and {n_step}")
        self.capacity = capacity
        self.frames = FrameStore(tuple(obs_shape), frame_stack,
                                 frame_capacity or capacity + capacity // 50 + frame_stack + n_step + 1)
        self.obs_shape = self.frames.obs_shape
        self.frame_stack = frame_stack
        self.frame_channels = self.frames.frame_channels
        self.frame_capacity = self.frames.capacity
        self.n_step = n_step
        self.priority_exponent = priority_exponent
        self._obs_frame = np.zeros(capacity, dtype=np.int64)
        self._ep_start = np.zeros(capacity, dtype=np.int64)
        self._action = np.zeros(capacity, dtype=np.int64)
        self._reward = np.zeros(capacity, dtype=np.float32)
        self._terminated = np.zeros(capacity, dtype=bool)
        self._ended = np.zeros(capacity, dtype=bool)
        self.tree = SumTree(capacity)
        self.max_priority = 1.0
        self._transitions_written = 0
        self._first_valid = 0
        self._ready_end = 0
        self._open_len = 0

    # --- writing -------------------------------------------------------------------------------------
    def add_reset(self, obs: np.ndarray) -> None:
        """Start an episode. An episode left open is closed as truncated, so no window crosses into this one."""
        left_open = self.frames.episode_start is not None and self._open_len > 0
        self.frames.start_episode(obs)
        if left_open:
            self._ended[(self._transitions_written - 1) % self.capacity] = True
        self._open_len = 0
        self._refresh()

    def add(self, action: int, reward: float, next_obs: np.ndarray, terminated: bool, truncated: bool) -> None:
        if self.frames.episode_start is None:
            raise RuntimeError("call add_reset(obs) at the start of every episode before add()")
        action_array = np.asarray(action)
        if action_array.ndim != 0 or action_array != int(action_array) or int(action_array) < 0:
            raise ValueError(f"action must be a non-negative integer index, got {action!r}")
        if not np.isfinite(reward):
            raise ValueError(f"reward must be finite, got {reward}")
        obs_frame = self.frames.written - 1
        self.frames.write(next_obs)
        slot = self._transitions_written % self.capacity
        self._obs_frame[slot] = obs_frame
        self._ep_start[slot] = self.frames.episode_start
        self._action[slot] = int(action_array)
        self._reward[slot] = reward
        self._terminated[slot] = bool(terminated)
        self._ended[slot] = bool(terminated or truncated)
        self._transitions_written += 1
        self._open_len += 1
        if terminated or truncated:
            self.frames.end_episode()
            self._open_len = 0
        self._refresh()

    def _holds(self, t: int) -> bool:
        slot = t % self.capacity
        return self.frames.holds_stack(int(self._obs_frame[slot]), int(self._ep_start[slot]))

    def _refresh(self) -> None:
        """Drop transitions whose slot or oldest frame is gone, then admit those whose window is complete."""
        old_first = self._first_valid
        first = max(old_first, self._transitions_written - self.capacity)
        while first < self._transitions_written and not self._holds(first):
            first += 1
        if first > old_first:
            dropped = np.arange(old_first, min(first, self._ready_end))
            self.tree.update(dropped % self.capacity, 0.0)
        self._first_valid = first
        pending = min(self.n_step - 1, self._open_len) if self.frames.episode_start is not None else 0
        ready_end = self._transitions_written - pending
        start = max(self._ready_end, first)
        if ready_end > start:
            self.tree.update(np.arange(start, ready_end) % self.capacity, self.max_priority)
        self._ready_end = max(self._ready_end, ready_end)

    # --- reading -------------------------------------------------------------------------------------
    def __len__(self) -> int:
        """Transitions that can be sampled now."""
        return max(0, self._ready_end - self._first_valid)

    @property
    def transitions_written(self) -> int:
        return self._transitions_written

    def nbytes(self) -> int:
        arrays = (self._obs_frame, self._ep_start, self._action, self._reward, self._terminated, self._ended,
                  self.tree.nodes)
        return self.frames.nbytes() + sum(a.nbytes for a in arrays)

    def _global_index(self, slots: np.ndarray) -> np.ndarray:
        # The live window [first_valid, written) is at most `capacity` long: each slot is one transition in it.
        return self._first_valid + (slots - self._first_valid) % self.capacity

    def probabilities(self, indices: np.ndarray) -> np.ndarray:
        """Sampling probability of each global index: priority^omega / sum."""
        return self.tree.values(np.asarray(indices) % self.capacity) / self.tree.total()

    def sample(self, batch_size: int, rng: np.random.Generator, priority_weight: float) -> RainbowBatch:
        """Stratified proportional sample; ``priority_weight`` is the importance-sampling exponent beta."""
        if len(self) == 0:
            raise RuntimeError("no complete n-step transition to sample yet")
        total = self.tree.total()
        prefix = (np.arange(batch_size) + rng.random(batch_size)) * (total / batch_size)
        slots = self.tree.find(prefix)
        probs = self.tree.values(slots) / total
        weights = (len(self) * probs) ** -priority_weight
        return self.gather(self._global_index(slots), (weights / weights.max()).astype(np.float32))

    def gather(self, indices: np.ndarray, weights: np.ndarray | None = None) -> RainbowBatch:
        """Batch for global transition indices whose n-step window is complete."""
        indices = np.asarray(indices, dtype=np.int64)
        if np.any(indices < self._first_valid) or np.any(indices >= self._ready_end):
            raise IndexError(f"transition indices must lie in the sampleable range [{self._first_valid}, "
                             f"{self._ready_end})")
        n = self.n_step
        window = indices[:, None] + np.arange(n)[None, :]
        written = window < self._transitions_written
        window_slots = window % self.capacity
        steps = window_steps(self._ended[window_slots] & written)
        mask = window_mask(steps, n)
        rewards = np.where(mask, self._reward[window_slots], 0.0).astype(np.float32)
        last_slots = (indices + steps - 1) % self.capacity
        terminal = self._terminated[last_slots].astype(np.float32)
        slots = indices % self.capacity
        obs = self.frames.stack(self._obs_frame[slots], self._ep_start[slots])
        next_obs = self.frames.stack(self._obs_frame[slots] + steps, self._ep_start[slots])
        if weights is None:
            weights = np.ones(len(indices), dtype=np.float32)
        return RainbowBatch(indices, obs, self._action[slots], rewards, steps, next_obs, terminal, weights)

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """New priorities (the per-sample loss) of sampled transitions; ones no longer sampleable are skipped."""
        indices = np.asarray(indices, dtype=np.int64)
        priorities = np.asarray(priorities, dtype=np.float64)
        if priorities.shape != indices.shape or not np.all(np.isfinite(priorities)) or np.any(priorities < 0):
            raise ValueError("priorities must be finite, >= 0 and one per index")
        live = (indices >= self._first_valid) & (indices < self._ready_end)
        values = (priorities[live] + _PRIORITY_EPS) ** self.priority_exponent
        self.tree.update(indices[live] % self.capacity, values)
        if values.size:
            self.max_priority = max(self.max_priority, float(values.max()))

    # --- persistence ---------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """Write atomically (tmp file + rename) so a kill mid-save keeps the previous file."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "wb") as fh:
            np.savez(
                fh, version=_FORMAT_VERSION, **self.frames.file_entries(), capacity=self.capacity,
                n_step=self.n_step, priority_exponent=self.priority_exponent, max_priority=self.max_priority,
                transitions_written=self._transitions_written, first_valid=self._first_valid,
                ready_end=self._ready_end, open_len=self._open_len, obs_frame=self._obs_frame, ep_start=self._ep_start,
                action=self._action, reward=self._reward, terminated=self._terminated, ended=self._ended,
                tree=self.tree.nodes,
            )
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str | os.PathLike) -> PrioritizedFrameReplay:
        try:
            data = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path}: not a readable replay buffer file ({exc})") from exc
        with data:
            if "n_step" not in data or int(data["version"]) != _FORMAT_VERSION:
                raise ValueError(f"{path}: not a prioritised replay file of format {_FORMAT_VERSION}")
            obs_shape, frame_stack, frame_capacity = FrameStore.geometry(data)
            buf = cls(int(data["capacity"]), obs_shape, frame_stack, int(data["n_step"]),
                      float(data["priority_exponent"]), frame_capacity)
            try:
                buf.frames.restore(data)
            except ValueError as exc:
                raise ValueError(f"{path}: {exc}") from None
            buf.max_priority = float(data["max_priority"])
            for name in ("transitions_written", "first_valid", "ready_end", "open_len"):
                setattr(buf, f"_{name}", int(data[name]))
            for name in ("obs_frame", "ep_start", "action", "reward", "terminated", "ended"):
                getattr(buf, f"_{name}")[:] = data[name]
            buf.tree.nodes[:] = data["tree"]
        return buf
