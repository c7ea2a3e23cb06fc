"""Agent families by ``AgentConfig.algo``: one builder per algorithm, one registry line each.

Every agent offers the same verbs to the workspace, written down as ``sslrl_core.protocols.Agent``:
``make_replay(capacity)``, ``random_action(rng)``, ``act(obs, step, eval_mode)``,
``train_step(replay, rng, step) -> metrics``, ``state_dict()`` and ``load_state_dict(state)``.
Metric values are floats or 0-dim tensors that are read only when logged (``sslrl_core.metrics``).
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import torch

from sslrl_core.config import AgentConfig, ConfigError
from sslrl_core.protocols import Agent, is_state_space

STATE_ALGOS = ("state-sac",)
"""Algorithms that learn from a state vector (the twin's ``obs_mode=state``) instead of pixels."""


def check_observations(cfg: AgentConfig, observation_space: gym.Space) -> None:
    """One-line ConfigError when the preset's algorithm cannot read the env's observations."""
    pixels = (isinstance(observation_space, gym.spaces.Box) and observation_space.dtype.name == "uint8"
              and len(observation_space.shape) == 3)
    if cfg.algo in STATE_ALGOS and not is_state_space(observation_space):
        raise ConfigError(f"agent {cfg.name!r} ({cfg.algo}) learns from a float32 state vector, the env gives "
                          f"{observation_space}; on the twin pass --env-arg obs_mode=state")
    if cfg.algo not in STATE_ALGOS and not pixels:
        raise ConfigError(f"agent {cfg.name!r} ({cfg.algo}) needs uint8 (C, H, W) pixel observations, the env gives "
                          f"{observation_space}; use the state-sac preset for a state env")


def build_sac(cfg: AgentConfig, observation_space: gym.Space, action_space: gym.Space, device: torch.device,
              frame_stack: int, seed: int) -> Agent:
    from sslrl_core.sac import SACAgent

    if not isinstance(action_space, gym.spaces.Box):
        raise ConfigError(f"SAC needs a continuous (Box) action space, the env has {action_space}; "
                          "use a Rainbow preset for discrete actions")
    return SACAgent(cfg, tuple(observation_space.shape), int(action_space.shape[0]), device,
                    num_frames=frame_stack, seed=seed)


def build_rainbow(cfg: AgentConfig, observation_space: gym.Space, action_space: gym.Space, device: torch.device,
                  frame_stack: int, seed: int) -> Agent:
    from sslrl_core.rainbow.agent import RainbowAgent

    if not isinstance(action_space, gym.spaces.Discrete):
        raise ConfigError(f"Rainbow needs a discrete action space, the env has {action_space}; "
                          "use a SAC preset for continuous actions")
    return RainbowAgent(cfg, tuple(observation_space.shape), int(action_space.n), device,
                        num_frames=frame_stack, seed=seed)


def build_state_sac(cfg: AgentConfig, observation_space: gym.Space, action_space: gym.Space, device: torch.device,
                    frame_stack: int, seed: int) -> Agent:
    from sslrl_core.state_sac import StateSACAgent, finite_bounds, state_sac_config

    if not isinstance(action_space, gym.spaces.Box):
        raise ConfigError(f"state SAC needs a continuous (Box) action space, the env has {action_space}")
    # A bounded state space (the twin reacher's) is scaled onto [-1, 1]; an unbounded one (DMC's) is fed as is.
    return StateSACAgent(int(observation_space.shape[0]), int(action_space.shape[0]), state_sac_config(cfg),
                         seed=seed, device=device, state_bounds=finite_bounds(observation_space))


AGENT_BUILDERS: dict[str, Callable[..., Agent]] = {
    "sac": build_sac,
    "rainbow": build_rainbow,
    "state-sac": build_state_sac,
}


def build_agent(cfg: AgentConfig, observation_space: gym.Space, action_space: gym.Space, device: torch.device,
                frame_stack: int, seed: int) -> Agent:
    if cfg.algo not in AGENT_BUILDERS:
        raise ConfigError(f"unknown algo {cfg.algo!r}; known: {', '.join(sorted(AGENT_BUILDERS))}")
    return AGENT_BUILDERS[cfg.algo](cfg, observation_space, action_space, device, frame_stack, seed)
