"""sslrl_core: pixel SAC and Rainbow with the paper's augmentations and self-supervised losses (torch + numpy).

The public names below are the API; everything else is an implementation detail. They load lazily, so that
``import sslrl_core.config`` (the CLI's first import) does not build torch modules it does not need::

    from sslrl_core import TrainConfig, Workspace, build_agent, load_agent_config
    cfg = load_agent_config("elo-sac-v3")
"""

from __future__ import annotations

import importlib
from typing import Any

# public name -> defining module (one line each; ``tests/core/test_contracts.py`` checks that every one resolves)
_EXPORTS: dict[str, str] = {
    # configuration
    "AgentConfig": "sslrl_core.config",
    "AugmentConfig": "sslrl_core.config",
    "EncoderConfig": "sslrl_core.config",
    "SSLLossConfig": "sslrl_core.config",
    "RainbowConfig": "sslrl_core.config",
    "TrainConfig": "sslrl_core.config",
    "ConfigError": "sslrl_core.config",
    "available_agents": "sslrl_core.config",
    "load_agent_config": "sslrl_core.config",
    "parse_overrides": "sslrl_core.config",
    # run settings: one declaration each, from which the CLI flags and the learner's ROS parameters are made
    "RunOptions": "sslrl_core.run_config",
    "train_config_for": "sslrl_core.run_config",
    "agent_for_run": "sslrl_core.run_config",
    "Setting": "sslrl_core.settings",
    "setting": "sslrl_core.settings",
    "declared": "sslrl_core.settings",
    "CheckpointedAgent": "sslrl_core.agent_state",
    # contracts
    "Agent": "sslrl_core.protocols",
    "check_pixel_env": "sslrl_core.protocols",
    "require_pixel_env": "sslrl_core.protocols",
    "EnvContractError": "sslrl_core.protocols",
    # agents and their parts
    "build_agent": "sslrl_core.agents",
    "SACAgent": "sslrl_core.sac",
    "StateSACAgent": "sslrl_core.state_sac",
    "RainbowAgent": "sslrl_core.rainbow.agent",
    "PixelEncoder": "sslrl_core.encoder",
    "build_augmentation": "sslrl_core.augment",
    "LOSSES": "sslrl_core.losses",
    "SSLLoss": "sslrl_core.losses",
    # data and training
    "Batch": "sslrl_core.replay",
    "FrameStore": "sslrl_core.frame_store",
    "FrameReplayBuffer": "sslrl_core.replay",
    "PrioritizedFrameReplay": "sslrl_core.rainbow.replay",
    "Workspace": "sslrl_core.workspace",
    # a run read back from its directory
    "load_run": "sslrl_core.run",
    "Run": "sslrl_core.run",
    "EnvSpec": "sslrl_core.run",
    "TransitionObserver": "sslrl_core.observers",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'sslrl_core' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this hook
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
