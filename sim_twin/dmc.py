"""DMControl pixel tasks as Gymnasium envs: render, action repeat and frame stack, one wrapper each.

``make_env("cheetah-run", seed=0)`` gives uint8 (3 * frame_stack, H, W) observations, an action Box in
[-1, 1], rewards summed over the repeated steps, and ``truncated`` at the task's time limit (DMC never
terminates, so the learner bootstraps through the limit as the authors do).
"""

from __future__ import annotations

from importlib import resources
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

from sim_twin.wrappers import ActionRepeat, CheckedAction, FrameStack


def dmc_settings() -> dict[str, Any]:
    text = resources.files("config").joinpath("envs/dmc.yaml").read_text()
    return yaml.safe_load(text)


def _per_task(table: dict[str, Any], task: str) -> Any:
    return table.get(task, table["default"])


class DMCPixels(gym.Env):
    """One dm_control task; each step returns the rendered RGB frame, channels first."""

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, domain: str, task: str, *, seed: int = 0, image_size: int = 100, camera_id: int = 0,
                 fast_render: bool = False, time_limit: float | None = None) -> None:
        from dm_control import suite  # imported here: dm_control is heavy and needs MUJOCO_GL set first

        if (domain, task) not in suite.ALL_TASKS:
            known = ", ".join(f"{d}-{t}" for d, t in suite.ALL_TASKS)
            raise ValueError(f"unknown DMControl task {domain}-{task}; known tasks: {known}")
        self._random = np.random.RandomState(seed)
        task_kwargs: dict[str, Any] = {"random": self._random}
        if time_limit is not None:
            task_kwargs["time_limit"] = float(time_limit)
        self._env = suite.load(domain, task, task_kwargs=task_kwargs)
        if fast_render:  # before the first render, which creates the GL context
            for field, value in dmc_settings()["fast_render"].items():
                setattr(self._env.physics.model.vis.quality, field, value)
        self.image_size = image_size
        self.camera_id = camera_id
        spec = self._env.action_spec()
        self._low, self._high = spec.minimum.astype(np.float32), spec.maximum.astype(np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=spec.shape, dtype=np.float32)
        self.observation_space = gym.spaces.Box(0, 255, (3, image_size, image_size), dtype=np.uint8)

    def frame(self) -> np.ndarray:
        """The current camera image, channels first (what an observation holds)."""
        pixels = self._env.physics.render(self.image_size, self.image_size, camera_id=self.camera_id)
        return np.ascontiguousarray(pixels.transpose(2, 0, 1))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._random.seed(seed)
        self._env.reset()
        return self.observe()

    def step_physics(self, action) -> tuple[float, bool, bool]:
        """One control step without rendering: (reward, terminated, truncated)."""
        # Map [-1, 1] to the task's own bounds (all suite tasks use [-1, 1], but do not assume it).
        scaled = self._low + (np.asarray(action, dtype=np.float32) + 1.0) * 0.5 * (self._high - self._low)
        timestep = self._env.step(scaled)
        last = timestep.last()
        terminated = bool(last and timestep.discount == 0.0)
        return float(timestep.reward or 0.0), terminated, bool(last and not terminated)

    def observe(self) -> tuple[np.ndarray, dict]:
        """The observation and info of the current state (subclasses add to the info)."""
        return self.frame(), {}

    def step(self, action):
        reward, terminated, truncated = self.step_physics(action)
        obs, info = self.observe()
        return obs, reward, terminated, truncated, info

    def render(self):
        return self.frame().transpose(1, 2, 0)

    def state_dict(self) -> dict[str, Any]:
        return {"random": self._random.get_state()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._random.set_state(state["random"])

    def close(self) -> None:
        self._env.close()


def make_env(task: str, *, seed: int = 0, image_size: int | None = None, frame_stack: int | None = None,
             action_repeat: int | None = None, fast_render: bool = False, camera_id: int | None = None,
             time_limit: float | None = None) -> gym.Env:
    """``task`` is ``domain-task`` (``cheetah-run``, ``ball_in_cup-catch``); unset options come from config/.

    ``time_limit`` shortens episodes (seconds of simulated time; the suite's default is 20 s for most tasks).
    """
    if "-" not in task:
        raise ValueError(f"DMControl task must be DOMAIN-TASK (e.g. cheetah-run), got {task!r}")
    domain, name = task.split("-", 1)
    settings = dmc_settings()
    env: gym.Env = DMCPixels(domain, name, seed=seed, image_size=image_size or settings["render_size"],
                             camera_id=_per_task(settings["camera_id"], task) if camera_id is None else camera_id,
                             fast_render=fast_render, time_limit=time_limit)
    env = ActionRepeat(env, action_repeat or _per_task(settings["action_repeat"], task))
    env = FrameStack(env, frame_stack or settings["frame_stack"])
    env = CheckedAction(env)  # outermost: every repeat of an action is checked once, before any physics
    env.action_space.seed(seed)
    return env
