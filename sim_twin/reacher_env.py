"""Gymnasium env `twin:reacher`: the paper's robot setting on the MuJoCo twin.

Observation: both cameras at image_size x image_size, stacked on the channel axis (top RGB then front RGB),
uint8 channels first; 1 frame and action repeat 1 by default, each a separate wrapper as in drqv2's `dmc.py`.
Action: [-1, 1]^3, a bounded Cartesian move of the suction cup. Reward 1 under the distance threshold, else
-1e-3. Episodes of 200 steps end with truncated=True.

``obs_mode="state"`` replaces the images with the low-dimensional state (tip xyz then cube xyz, metres in the robot
frame, float32) and renders nothing: the task's own check, and the cheap run a state agent learns from.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np

from sim_twin.arm import UArmTwin
from sim_twin.config import TwinConfig
from sim_twin.reacher_task import TASKS, ReacherConfig, ReacherTask
from sim_twin.wrappers import ActionRepeat, FrameStack

ENV_ID = "sim_twin/Reacher-v0"
OBS_MODES = ("pixels", "state")


class TwinReacherEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        task: ReacherConfig | None = None,
        twin_config: TwinConfig | None = None,
        image_size: int = 100,
        seed: int | None = None,
        obs_mode: str = "pixels",
    ) -> None:
        if image_size < 8:
            raise ValueError(f"image_size must be >= 8, got {image_size}")
        if obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {obs_mode!r}")
        self.task = ReacherTask(task or ReacherConfig())
        self.twin = UArmTwin(twin_config, seed=seed)
        self.image_size = image_size
        self.obs_mode = obs_mode
        if obs_mode == "state":
            low, high = self.task.state_bounds_m(self.twin)
            self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        else:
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
        return self._observe(), info

    def _observe(self) -> np.ndarray:
        if self.obs_mode == "state":
            return self.task.get_state(self.twin)
        return self.task.get_observation(self.twin, self.image_size)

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
        return self._observe(), reward, False, truncated, info

    def render(self) -> np.ndarray:
        return self.twin.render("top")

    def close(self) -> None:
        self.twin.close()


def make_env(
    task: str = "reacher",
    *,
    seed: int = 0,
    image_size: int = 100,
    frame_stack: int | None = None,
    action_repeat: int | None = None,
    fast_render: bool = False,
    obs_mode: str = "pixels",
    **kwargs: Any,
) -> gym.Env:
    """Build the twin reacher (``task``: a name in TASKS, e.g. reacher_easy). kwargs: any ReacherConfig field (e.g.
    reset_mode="drop", distance_threshold_mm=30) and `twin_config` (a TwinConfig; fast_render overrides its flag).
    obs_mode: "pixels" (the paper's two views) or "state" (tip and cube xyz, no rendering)."""
    if task not in TASKS:
        raise ValueError(f"unknown twin task {task!r}; known tasks: {sorted(TASKS)}")
    twin_config: TwinConfig = kwargs.pop("twin_config", None) or TwinConfig()
    twin_config = replace(twin_config, fast_render=fast_render)
    env: gym.Env = TwinReacherEnv(TASKS[task](**kwargs), twin_config, image_size=image_size, seed=seed,
                                     obs_mode=obs_mode)
    env = ActionRepeat(env, 1 if action_repeat is None else action_repeat)
    env = FrameStack(env, 1 if frame_stack is None else frame_stack)  # stacks agent steps, not repeats
    env.action_space.seed(seed)
    return env


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="sim_twin.reacher_env:make_env")
