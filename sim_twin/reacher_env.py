"""Gymnasium env `twin:reacher`: the paper's robot setting on the MuJoCo twin.

Observation: both cameras at image_size x image_size, stacked on the channel axis (top RGB then front RGB),
uint8 channels first; 1 frame and action repeat 1 by default, each a separate wrapper as in drqv2's `dmc.py`.
Action: [-1, 1]^3, a bounded Cartesian move of the suction cup. Reward 1 under the distance threshold, else
-1e-3. Episodes of 200 steps end with truncated=True.
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np

from sim_twin.arm import UArmTwin
from sim_twin.config import TwinConfig
from sim_twin.reacher_task import TASKS, ReacherConfig, ReacherTask

ENV_ID = "sim_twin/Reacher-v0"


class TwinReacherEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        task: ReacherConfig | None = None,
        twin_config: TwinConfig | None = None,
        image_size: int = 100,
        seed: int | None = None,
    ) -> None:
        if image_size < 8:
            raise ValueError(f"image_size must be >= 8, got {image_size}")
        self.task = ReacherTask(task or ReacherConfig())
        self.twin = UArmTwin(twin_config, seed=seed)
        self.image_size = image_size
        self.observation_space = gym.spaces.Box(0, 255, (6, image_size, image_size), np.uint8)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.render_mode = "rgb_array"
        self._random = np.random.default_rng(seed)
        self._steps = 0

    # All episode randomness comes from this generator; saving it lets a resumed run replay the episodes.
    def state_dict(self) -> dict[str, Any]:
        return {"random": self._random.bit_generator.state, "steps": self._steps}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._random.bit_generator.state = state["random"]
        self._steps = int(state.get("steps", 0))

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            self._random = np.random.default_rng(seed)
        self.task.initialize_episode(self.twin, self._random)
        self._steps = 0
        _, distance, success = self.task.get_reward(self.twin)
        info = {"distance_mm": distance, "success": success, "cube_mm": self.twin.cube_position_mm().copy()}
        if self.task.last_reset is not None and self.task.config.reset_mode == "drop":
            info["reset_attempts"] = self.task.last_reset.attempts
            info["reset_fallback"] = not self.task.last_reset.success
        return self.task.get_observation(self.twin, self.image_size), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (3,):
            raise ValueError(f"action must have shape (3,), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        target = self.task.target_for_action(self.twin, np.clip(a, -1.0, 1.0))
        self.twin.move_to(target, self.task.config.move_speed_mm_per_s)
        self._steps += 1
        reward, distance, success = self.task.get_reward(self.twin)
        truncated = self._steps >= self.task.config.episode_steps
        info = {"distance_mm": distance, "success": success, "tip_mm": self.twin.position_mm().copy()}
        return self.task.get_observation(self.twin, self.image_size), reward, False, truncated, info

    def render(self) -> np.ndarray:
        return self.twin.render("top")

    def close(self) -> None:
        self.twin.close()


class _StatefulWrapper(gym.Wrapper):
    """Forwards the env's generator state through the wrapper stack (Gymnasium wrappers do not)."""

    def state_dict(self) -> dict[str, Any]:
        return self.env.get_wrapper_attr("state_dict")()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.env.get_wrapper_attr("load_state_dict")(state)


class ActionRepeat(_StatefulWrapper):
    """Repeat each action k times, summing rewards and stopping at the episode's end."""

    def __init__(self, env: gym.Env, action_repeat: int) -> None:
        super().__init__(env)
        if action_repeat < 1:
            raise ValueError(f"action_repeat must be >= 1, got {action_repeat}")
        self.action_repeat = action_repeat

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        total = 0.0
        for _ in range(self.action_repeat):
            obs, reward, terminated, truncated, info = self.env.step(action)
            total += float(reward)
            if terminated or truncated:
                break
        return obs, total, terminated, truncated, info


class FrameStack(_StatefulWrapper):
    """Concatenate the last k observations on the channel axis (each returned array is new memory)."""

    def __init__(self, env: gym.Env, frame_stack: int) -> None:
        super().__init__(env)
        if frame_stack < 1:
            raise ValueError(f"frame_stack must be >= 1, got {frame_stack}")
        self.frame_stack = frame_stack
        space = env.observation_space
        self.observation_space = gym.spaces.Box(
            0, 255, (space.shape[0] * frame_stack, *space.shape[1:]), np.uint8
        )
        self._frames: deque[np.ndarray] = deque(maxlen=frame_stack)

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        for _ in range(self.frame_stack):
            self._frames.append(obs)
        return np.concatenate(self._frames, axis=0), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._frames.append(obs)
        return np.concatenate(self._frames, axis=0), reward, terminated, truncated, info


def make_env(
    task: str = "reacher",
    *,
    seed: int = 0,
    image_size: int = 100,
    frame_stack: int | None = None,
    action_repeat: int | None = None,
    fast_render: bool = False,
    **kwargs: Any,
) -> gym.Env:
    """Build the twin reacher. kwargs: any ReacherConfig field (e.g. reset_mode="drop",
    distance_threshold_mm=30) and `twin_config` (a TwinConfig; fast_render overrides its flag)."""
    if task not in TASKS:
        raise ValueError(f"unknown twin task {task!r}; known tasks: {sorted(TASKS)}")
    twin_config: TwinConfig = kwargs.pop("twin_config", None) or TwinConfig()
    twin_config = replace(twin_config, fast_render=fast_render)
    env: gym.Env = TwinReacherEnv(TASKS[task](**kwargs), twin_config, image_size=image_size, seed=seed)
    env = FrameStack(env, 1 if frame_stack is None else frame_stack)
    env = ActionRepeat(env, 1 if action_repeat is None else action_repeat)
    env.action_space.seed(seed)
    return env


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="sim_twin.reacher_env:make_env")
