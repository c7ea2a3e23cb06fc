"""Tiny agent configurations that keep CPU tests fast: small images, small MLPs, small batches."""

from __future__ import annotations

import numpy as np

from sslrl_core.config import AgentConfig, load_agent_config
from sslrl_core.replay import Batch

TINY = {"hidden_dim": 32, "batch_size": 8, "rl_aug": {"out_size": 32}, "ssl_aug": {"out_size": 32}}


def tiny_agent_config(preset: str = "sac-aug-100", **extra) -> AgentConfig:
    overrides = dict(TINY)
    if preset in ("sac-aug-100", "sac-aug-88", "drq-88", "drq-100"):
        overrides["rl_aug"] = {"out_size": 32, "magnitude": 40}
        overrides["ssl_aug"] = {"out_size": 32, "magnitude": 40}
    overrides.update(extra)
    return load_agent_config(preset, overrides)


def random_batch(rng: np.random.Generator, batch: int = 8, channels: int = 9, size: int = 40,
                 action_dim: int = 2) -> Batch:
    return Batch(
        obs=rng.integers(0, 256, (batch, channels, size, size), dtype=np.uint8),
        action=rng.uniform(-1, 1, (batch, action_dim)).astype(np.float32),
        reward=rng.normal(size=(batch, 1)).astype(np.float32),
        next_obs=rng.integers(0, 256, (batch, channels, size, size), dtype=np.uint8),
        not_done=np.ones((batch, 1), np.float32),
    )
