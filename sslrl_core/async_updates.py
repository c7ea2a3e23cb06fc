"""Asynchronous learning for real-time control: gradient updates run in another process, so slow updates
never stretch the control cycle (the ReLoD / SenseAct split).

The acting process keeps a copy of the agent for ``act`` and forwards every transition to the update
process, which holds its own replay buffer and runs at most ``max_updates_per_step`` updates per collected
transition, sending fresh actor weights back every ``sync_every`` updates. Checkpoints ask the update
process for the full agent state, so a killed learner resumes from its last checkpoint and buffer.
Async runs are not bit-reproducible: how many updates fit between two steps depends on timing.
"""

from __future__ import annotations

import queue
import time
from collections import defaultdict
from typing import Any

import numpy as np
import torch
import torch.multiprocessing as mp

from sslrl_core.config import AgentConfig
from sslrl_core.metrics import to_floats
from sslrl_core.replay import FrameReplayBuffer
from sslrl_core.sac import SACAgent

_REPLY_TIMEOUT_S = 120.0


class ForwardingReplay:
    """A local replay buffer (saved with checkpoints) whose writes are also sent to the update process."""

    def __init__(self, buffer: FrameReplayBuffer, events: Any) -> None:
        self.buffer = buffer
        self.events = events

    def add_reset(self, obs: np.ndarray) -> None:
        self.buffer.add_reset(obs)
        self.events.put(("reset", np.array(obs)))

    def add(self, action, reward, next_obs, terminated, truncated) -> None:
        self.buffer.add(action, reward, next_obs, terminated, truncated)
        self.events.put(("add", np.array(action, np.float32), float(reward), np.array(next_obs), bool(terminated),
                         bool(truncated)))

    def __len__(self) -> int:
        return len(self.buffer)

    @property
    def transitions_written(self) -> int:
        return self.buffer.transitions_written

    def save(self, path) -> None:
        self.buffer.save(path)


def _update_loop(cfg: AgentConfig, obs_shape, action_dim: int, num_frames: int, seed: int, capacity: int,
                 max_updates_per_step: float, sync_every: int, threads: int, events, control, replies,
                 weights, metrics_out) -> None:
    torch.set_num_threads(threads)
    torch.manual_seed(seed)
    agent = SACAgent(cfg, obs_shape, action_dim, "cpu", num_frames=num_frames, seed=seed)
    buffer = agent.make_replay(capacity)
    rng = np.random.default_rng(seed + 1)
    learning = False
    added = 0
    updates = 0
    sums: dict[str, float] = defaultdict(float)
    count = 0
    while True:
        try:  # control first: checkpoints and shutdown must not wait behind updates
            message = control.get_nowait()
        except queue.Empty:
            message = None
        if message is not None:
            kind = message[0]
            if kind == "stop":
                return
            if kind == "state":
                replies.put(agent.state_dict())
            elif kind == "load":
                agent.load_state_dict(message[1])
            elif kind == "buffer":  # resume: the checkpoint's replay, read from its file
                buffer = FrameReplayBuffer.load(message[1])
                added = buffer.transitions_written
                updates = int(added * max_updates_per_step)
            elif kind == "learn":
                learning = True
        drained = 0
        while drained < 64:
            try:
                event = events.get_nowait()
            except queue.Empty:
                break
            if event[0] == "reset":
                buffer.add_reset(event[1])
            else:
                buffer.add(*event[1:])
                added += 1
            drained += 1
        if learning and len(buffer) > 0 and updates < max_updates_per_step * added:
            for key, value in to_floats(agent.train_step(buffer, rng)).items():
                sums[key] += value
            count += 1
            updates += 1
            if updates % sync_every == 0:
                _put_latest(weights, {k: v.clone() for k, v in agent.actor.state_dict().items()})
                _put_latest(metrics_out, {**{k: v / count for k, v in sums.items()}, "async/updates": updates,
                                          "async/transitions": added})
                sums.clear()
                count = 0
        elif drained == 0:
            time.sleep(0.002)  # nothing to learn from yet: wait for the next transition


def _put_latest(q, item) -> None:
    """Keep only the newest item in a size-1 queue."""
    try:
        q.get_nowait()
    except queue.Empty:
        pass
    q.put(item)


class AsyncSACAgent:
    """The agent verbs of ``SACAgent`` with the updates moved to a child process."""

    def __init__(self, cfg: AgentConfig, obs_shape, action_dim: int, device, num_frames: int, seed: int,
                 capacity: int, max_updates_per_step: float = 1.0, sync_every: int = 10, threads: int = 1) -> None:
        if max_updates_per_step <= 0:
            raise ValueError("max_updates_per_step must be > 0")
        self.cfg = cfg
        self.local = SACAgent(cfg, obs_shape, action_dim, device, num_frames=num_frames, seed=seed)
        self.capacity = capacity
        ctx = mp.get_context("spawn")
        self.events, self.control, self.replies = ctx.Queue(), ctx.Queue(), ctx.Queue()
        self.weights, self.metrics = ctx.Queue(maxsize=1), ctx.Queue(maxsize=1)
        self.process = ctx.Process(
            target=_update_loop, name="sslrl-updates", daemon=True,
            args=(cfg, tuple(obs_shape), action_dim, num_frames, seed, capacity, max_updates_per_step,
                  sync_every, threads, self.events, self.control, self.replies, self.weights, self.metrics))
        self.process.start()
        self._learning = False
        self._last_metrics: dict[str, float] = {}

    uniform_seed_actions = True

    def make_replay(self, capacity: int) -> ForwardingReplay:
        return ForwardingReplay(self.local.make_replay(capacity), self.events)

    def load_replay(self, path) -> ForwardingReplay:
        buffer = FrameReplayBuffer.load(path)
        self.control.put(("buffer", str(path)))
        return ForwardingReplay(buffer, self.events)

    def random_action(self, rng: np.random.Generator) -> np.ndarray:
        return self.local.random_action(rng)

    def act(self, obs: np.ndarray, step: int = 0, eval_mode: bool = False) -> np.ndarray:
        try:
            self.local.actor.load_state_dict(self.weights.get_nowait())
        except queue.Empty:
            pass
        return self.local.act(obs, step, eval_mode)

    def train_step(self, replay, rng, step: int = 0) -> dict[str, float]:
        if not self.process.is_alive():
            raise RuntimeError(f"the update process died (exit code {self.process.exitcode})")
        if not self._learning:
            self.control.put(("learn",))
            self._learning = True
        try:
            self._last_metrics = self.metrics.get_nowait()
        except queue.Empty:
            return {}
        return self._last_metrics

    def state_dict(self) -> dict[str, Any]:
        self.control.put(("state",))
        try:
            return self.replies.get(timeout=_REPLY_TIMEOUT_S)
        except queue.Empty as exc:
            raise RuntimeError("the update process did not send its state for the checkpoint") from exc

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.local.load_state_dict(state)
        self.control.put(("load", state))

    def close(self) -> None:
        if self.process.is_alive():
            self.control.put(("stop",))
            self.process.join(timeout=10)
            if self.process.is_alive():
                self.process.kill()
