"""The Gymnasium wrappers every pixel env family composes, one concern each (DrQ-v2's ``dmc.py`` shape):
action checks, action repeat, frame stacking. They forward ``state_dict``/``load_state_dict`` (the env's random
generators, for exact resume) through the stack, which Gymnasium's wrappers do not."""

from __future__ import annotations

from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np


class StatefulWrapper(gym.Wrapper):
    def state_dict(self) -> dict[str, Any]:
        return self.env.get_wrapper_attr("state_dict")()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.env.get_wrapper_attr("load_state_dict")(state)


class CheckedAction(StatefulWrapper):
    """Refuses NaN/inf, wrong shapes and out-of-range actions with a clear error instead of simulating them."""

    def step(self, action):
        action = np.asarray(action, dtype=np.float32)
        if action.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {action.shape}")
        if not np.all(np.isfinite(action)):
            raise ValueError(f"action contains NaN or inf: {action}")
        if np.any(np.abs(action) > 1.0 + 1e-6):
            raise ValueError(f"action outside [-1, 1]: {action}")
        return self.env.step(action)


class ActionRepeat(StatefulWrapper):
    """Repeat each action ``repeat`` times, summing rewards, stopping at the episode's end (dmc2gym's frame_skip).

    Wrapping an env that offers ``step_physics(action) -> (reward, terminated, truncated)`` and
    ``observe() -> (obs, info)`` directly, only the last repeat is rendered (rendering is ~99 % of a CPU step).
    """

    def __init__(self, env: gym.Env, repeat: int) -> None:
        super().__init__(env)
        if repeat < 1:
            raise ValueError(f"action_repeat must be >= 1, got {repeat}")
        self.action_repeat = repeat
        self._fast = hasattr(env, "step_physics") and hasattr(env, "observe")

    def step(self, action):
        total = 0.0
        if not self._fast:
            for _ in range(self.action_repeat):
                obs, reward, terminated, truncated, info = self.env.step(action)
                total += float(reward)
                if terminated or truncated:
                    break
            return obs, total, terminated, truncated, info
        for _ in range(self.action_repeat):
            reward, terminated, truncated = self.env.step_physics(action)
            total += float(reward)
            if terminated or truncated:
                break
        obs, info = self.env.observe()
        return obs, total, terminated, truncated, info


class FrameStack(StatefulWrapper):
    """Concatenate the last ``k`` observations on the channel axis; a new episode repeats its first frame.
    Every returned array is new memory."""

    def __init__(self, env: gym.Env, k: int) -> None:
        super().__init__(env)
        if k < 1:
            raise ValueError(f"frame_stack must be >= 1, got {k}")
        self.frame_stack = k
        self._frames: deque[np.ndarray] = deque(maxlen=k)
        space = env.observation_space
        # The inner space's bounds and dtype, k times along the first axis (uint8 frames, or a float state vector).
        self.observation_space = gym.spaces.Box(np.concatenate([space.low] * k, axis=0),
                                                np.concatenate([space.high] * k, axis=0), dtype=space.dtype)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        for _ in range(self.frame_stack):
            self._frames.append(obs)
        return np.concatenate(self._frames, axis=0), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._frames.append(obs)
        return np.concatenate(self._frames, axis=0), reward, terminated, truncated, info
