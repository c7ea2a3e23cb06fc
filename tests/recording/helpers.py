"""Synthetic runs for recording tests: deterministic observations, actions and episode ends, no env."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from sslrl.recording.recorder import BagRecorder
from sslrl_core.replay import FrameReplayBuffer


def synthetic_events(seed: int, obs_shape: tuple[int, int, int], frame_stack: int, action_dim: int,
                     lengths: list[int], ends: list[str], with_info: bool = True) -> Iterator[tuple[str, Any]]:
    """("reset", (obs, info)) and ("step", (action, reward, next_obs, terminated, truncated, info)) events.

    Observations stack frames exactly like the envs do (a new episode repeats its first frame)."""
    rng = np.random.default_rng(seed)
    c = obs_shape[0] // frame_stack
    for length, end in zip(lengths, ends, strict=True):
        frames = [rng.integers(0, 256, (c, *obs_shape[1:]), dtype=np.uint8)] * frame_stack
        info = {"state": rng.normal(size=4), "cube_mm": rng.uniform(100, 200, 3)} if with_info else {}
        yield "reset", (np.concatenate(frames), info)
        for t in range(length):
            frames = frames[1:] + [rng.integers(0, 256, (c, *obs_shape[1:]), dtype=np.uint8)]
            last = t == length - 1
            info = ({"state": rng.normal(size=4), "tip_mm": rng.uniform(100, 200, 3), "distance_mm": 12.5,
                     "success": bool(t % 2)} if with_info else {})
            yield "step", (rng.uniform(-1, 1, action_dim).astype(np.float32), float(rng.normal()),
                           np.concatenate(frames), last and end == "terminated", last and end == "truncated", info)


def record(path: Path, events, obs_shape, frame_stack, action_dim, **recorder_kwargs) -> FrameReplayBuffer:
    """Feed the events to a recorder and to a replay buffer (the reference); returns the buffer."""
    buffer = FrameReplayBuffer(10_000, obs_shape, frame_stack, (action_dim,))
    clock = iter(range(10**9, 10**12, 10**6))  # 1 ms per step: deterministic stamps
    recorder = BagRecorder(path, obs_shape, frame_stack, action_dim, clock=lambda: next(clock), **recorder_kwargs)
    with recorder:
        for kind, payload in events:
            if kind == "reset":
                buffer.add_reset(payload[0])
                recorder.on_reset(*payload)
            else:
                buffer.add(*payload[:5])
                recorder.on_step(*payload)
    return buffer


# A tiny DMControl run (as tests/core/test_train_dmc.py): 25-step episodes, 40 px frames, small nets.
TINY_TRAIN = [
    "--env", "dmc:cartpole-swingup", "--env-arg", "time_limit=2", "--seed", "3", "--seed-steps", "20",
    "--batch-size", "8", "--image-size", "40", "--set", "rl_aug.out_size=32", "--set", "rl_aug.magnitude=40",
    "--set", "ssl_aug.out_size=32", "--set", "ssl_aug.magnitude=40", "--set", "hidden_dim=32",
    "--eval-every", "0", "--eval-episodes", "1", "--checkpoint-every", "100000", "--fast-render", "--threads", "1",
    "--quiet",
]
