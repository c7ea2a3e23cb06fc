"""Tiny Rainbow runs for CPU tests: 40 px frames, small heads and supports, batch 4, short capped episodes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sslrl.envs import env_factory
from sslrl_core.config import AgentConfig, TrainConfig, deep_merge, load_agent_config
from sslrl_core.workspace import Workspace

TINY_RAINBOW: dict[str, Any] = {
    "batch_size": 4,
    "rainbow": {"hidden_dim": 16, "atoms": 11, "n_step": 3, "aug_crop": 36, "target_update": 25,
                "priority_weight_steps": 100},
}
TINY_IMAGE = 40


def tiny_rainbow_config(preset: str = "eff-rainbow", **extra: Any) -> AgentConfig:
    return load_agent_config(preset, deep_merge(TINY_RAINBOW, extra))


def tiny_train_config(steps: int = 600, **extra: Any) -> TrainConfig:
    """``steps`` are env steps: 600 = 150 agent steps at action repeat 4, the first 50 random."""
    kwargs: dict[str, Any] = {"env": "atari:pong", "seed": 1, "steps": steps, "seed_steps": 50,
                              "replay_capacity": 1000, "image_size": TINY_IMAGE, "eval_every": 0, "eval_episodes": 1,
                              "checkpoint_every": 200, "num_threads": 1, "device": "cpu",
                              "env_kwargs": {"max_episode_frames": 240}}
    kwargs.update(extra)
    return TrainConfig(**kwargs)


def run_workspace(train_cfg: TrainConfig, agent_cfg: AgentConfig, out: Path, resume: bool = False) -> dict[str, Any]:
    workspace = Workspace(train_cfg, agent_cfg, env_factory(train_cfg), out, resume=resume, progress=False)
    return workspace.train()
