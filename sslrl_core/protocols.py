"""The two contracts the training loop relies on, written down once: what an agent offers and what an env exposes.

``Agent`` is the verb set of SAC and Rainbow (``sslrl_core.agents`` builds them); ``check_pixel_env`` states what
every environment family (DMControl, the twin, Atari, the robot over topics) must give the workspace, and says in
one message what is missing. Both are checked by ``tests/core/test_contracts.py`` over every preset and family.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np


@runtime_checkable
class Agent(Protocol):
    """An agent as the workspace drives it (drqv2's verbs plus its own replay)."""

    uniform_seed_actions: bool
    """True: uniform random actions during the seed steps (SAC); false: the agent acts from the first step and only
    the updates wait (data-efficient Rainbow's noisy network)."""

    def make_replay(self, capacity: int) -> Any:
        """The replay buffer this agent samples from (frame-indexed, uniform or prioritised)."""

    def load_replay(self, path: Any) -> Any:
        """A replay buffer saved by ``save`` of one ``make_replay`` made, placed where this agent samples from."""

    def random_action(self, rng: np.random.Generator) -> Any:
        """An action for the seed steps, drawn from ``rng`` only."""

    def act(self, obs: np.ndarray, step: int = 0, eval_mode: bool = False) -> Any:
        """The action for one observation; deterministic when ``eval_mode``."""

    def train_step(self, replay: Any, rng: np.random.Generator, step: int = 0) -> dict[str, float]:
        """Sample from ``replay`` and do one update; a flat dict of metrics (``train/...`` keys)."""

    def state_dict(self) -> dict[str, Any]:
        """Networks, optimisers and generators: everything an exact resume needs."""

    def load_state_dict(self, state: dict[str, Any]) -> None: ...

    def close(self) -> None:
        """Release what the agent runs beside training (a prefetch thread, an update process)."""


class EnvContractError(ValueError):
    """An environment does not give the workspace what it needs; the message lists every problem."""


def check_pixel_env(env: gym.Env) -> list[str]:
    """Problems with ``env`` as a pixel-RL env for the workspace (empty when it conforms).

    The contract: Gymnasium's API; observations uint8 (C, H, W), the same channels per stacked frame (3 per
    camera for RGB, 1 for Atari's gray), or a float32 state vector (N,) for a state agent (the twin's
    ``obs_mode="state"``; the agent builder refuses a pixel agent on it); ``frame_stack`` and ``action_repeat``
    readable through the wrappers
    (``get_wrapper_attr``); a Box action space in [-1, 1] (SAC) or a Discrete one (Rainbow).
    """
    problems: list[str] = []
    space = env.observation_space
    pixels = isinstance(space, gym.spaces.Box) and space.dtype == np.uint8 and len(space.shape) == 3
    if not pixels and not is_state_space(space):
        problems.append(f"observations must be a uint8 Box of shape (C, H, W) or a float32 state vector, got {space}")
    attrs: dict[str, int] = {}
    for name in ("frame_stack", "action_repeat"):
        try:
            value = env.get_wrapper_attr(name)
        except AttributeError:
            problems.append(f"no {name!r} attribute on the env or its wrappers")
            continue
        if not isinstance(value, int | np.integer) or value < 1:
            problems.append(f"{name} must be a positive int, got {value!r}")
        else:
            attrs[name] = int(value)
    if not problems and pixels and space.shape[0] % attrs["frame_stack"] != 0:
        problems.append(f"{space.shape[0]} channels do not split into frame_stack {attrs['frame_stack']} frames")
    action = env.action_space
    if isinstance(action, gym.spaces.Box):
        if not (np.all(action.low == -1.0) and np.all(action.high == 1.0)):
            problems.append(f"a continuous action space must be [-1, 1]^n, got {action}")
    elif not isinstance(action, gym.spaces.Discrete):
        problems.append(f"actions must be a Box or a Discrete space, got {action}")
    return problems


def is_state_space(space: gym.Space) -> bool:
    """A low-dimensional state observation: a float32 Box of shape (N,)."""
    return isinstance(space, gym.spaces.Box) and space.dtype == np.float32 and len(space.shape) == 1


def require_pixel_env(env: gym.Env, name: str = "the environment") -> None:
    problems = check_pixel_env(env)
    if problems:
        raise EnvContractError(f"{name} does not meet the pixel env contract: " + "; ".join(problems))
