"""Atari games through ale-py (ROMs ship in its wheel; nothing downloads), with the paper's preprocessing.

``make_env("frostbite", seed=0)`` gives uint8 (4, 84, 84) observations (grayscale, 4 stacked frames), the
game's minimal action set as ``Discrete``, and raw game rewards (clipping happens in the learning update).
Each step repeats the action 4 times and max-pools the last two screens; episodes start with 0..29 random
no-ops, never use sticky actions, and are truncated at 108k frames. ``terminal_on_life_loss`` ends an episode at
each lost life (the authors' training setting, on by default); the next ``reset`` then continues the same game with
one no-op. An evaluation env plays whole games: the workspace calls ``for_evaluation()`` on its eval env, which turns
life-loss terminals off, so scores are game scores as the paper reports them. Settings come from
``config/envs/atari.yaml``.
"""

from __future__ import annotations

from collections import deque
from importlib import resources
from typing import Any

import cv2
import gymnasium as gym
import numpy as np
import yaml
from ale_py import ALEInterface, ALEState, LoggerMode, roms

from sim_twin.wrappers import FrameStack

ALEInterface.setLoggerMode(LoggerMode.Error)


def atari_settings() -> dict[str, Any]:
    return yaml.safe_load(resources.files("config").joinpath("envs/atari.yaml").read_text())


def known_games() -> list[str]:
    return sorted(roms.get_all_rom_ids())


class AtariGame(gym.Env):
    """One ALE game: action repeat with max-pool, no-op starts, optional life-loss terminals, 84 x 84 gray."""

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, game: str, *, seed: int = 0, frame_size: int = 84, action_repeat: int = 4, noop_max: int = 30,
                 max_episode_frames: int = 108_000, repeat_action_probability: float = 0.0,
                 terminal_on_life_loss: bool = False) -> None:
        if action_repeat < 1 or noop_max < 0 or frame_size < 1:
            raise ValueError("action_repeat and frame_size must be >= 1 and noop_max >= 0")
        self.game = game
        self.frame_size = frame_size
        self.action_repeat = action_repeat
        self.noop_max = noop_max
        self.terminal_on_life_loss = terminal_on_life_loss
        self._rng = np.random.default_rng(seed)
        self.ale = ALEInterface()
        self.ale.setInt("random_seed", int(seed) % 2**31)
        self.ale.setInt("max_num_frames_per_episode", int(max_episode_frames))
        self.ale.setFloat("repeat_action_probability", float(repeat_action_probability))
        self.ale.setInt("frame_skip", 1)
        self.ale.loadROM(roms.get_rom_path(game))
        self._actions = list(self.ale.getMinimalActionSet())
        self.action_space = gym.spaces.Discrete(len(self._actions))
        self.observation_space = gym.spaces.Box(0, 255, (1, frame_size, frame_size), dtype=np.uint8)
        self._lives = self.ale.lives()
        self._life_lost = False

    def for_evaluation(self) -> None:
        """Play whole games from now on (evaluation): a lost life no longer ends the episode."""
        self.terminal_on_life_loss = False
        self._life_lost = False

    def _screen(self) -> np.ndarray:
        gray = self.ale.getScreenGrayscale()
        return cv2.resize(gray, (self.frame_size, self.frame_size), interpolation=cv2.INTER_LINEAR)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        if self._life_lost:
            # A lost life ended the last episode: continue the game (Kaixhin's env does one no-op).
            self._life_lost = False
            self.ale.act(self._actions[0])
        else:
            self.ale.reset_game()
            for _ in range(int(self._rng.integers(self.noop_max)) if self.noop_max > 0 else 0):
                self.ale.act(self._actions[0])  # the minimal action set starts with NOOP
                if self.ale.game_over():
                    self.ale.reset_game()
        self._lives = self.ale.lives()
        return self._screen()[None], {"lives": self._lives}

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action must be an integer in [0, {self.action_space.n}), got {action!r}")
        reward, screens = 0.0, deque(maxlen=2)
        for _ in range(self.action_repeat):
            reward += self.ale.act(self._actions[int(action)])
            screens.append(self._screen())
            if self.ale.game_over():
                break
        frame = np.maximum(screens[0], screens[-1])
        terminated = self.ale.game_over(with_truncation=False)
        truncated = self.ale.game_truncated() and not terminated
        lives = self.ale.lives()
        if self.terminal_on_life_loss and 0 < lives < self._lives and not (terminated or truncated):
            self._life_lost = True
            terminated = True
        self._lives = lives
        return frame[None], float(reward), terminated, truncated, {"lives": lives}

    def render(self):
        return self.ale.getScreenRGB()

    def state_dict(self) -> dict[str, Any]:
        """The no-op RNG and the emulator state, so a resume between episodes (even mid-game after a lost
        life) replays the same episodes."""
        ale_state = np.frombuffer(self.ale.cloneState().serialize(), dtype=np.uint8).copy()
        return {"rng": self._rng.bit_generator.state, "ale": ale_state, "lives": self._lives,
                "life_lost": self._life_lost}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._rng.bit_generator.state = state["rng"]
        self.ale.restoreState(ALEState(np.asarray(state["ale"], dtype=np.uint8).tobytes()))
        self._lives = int(state["lives"])
        self._life_lost = bool(state["life_lost"])


def make_env(task: str, *, seed: int = 0, image_size: int | None = None, frame_stack: int | None = None,
             action_repeat: int | None = None, fast_render: bool = False, noop_max: int | None = None,
             max_episode_frames: int | None = None, terminal_on_life_loss: bool | None = None) -> gym.Env:
    """``task`` is an ALE game id (``frostbite``, ``battle_zone``; dashes also accepted). ``fast_render`` is ignored.

    ``image_size`` is the side of the stored grayscale frames (84 in the paper); unset options come from config/.
    """
    game = task.replace("-", "_").lower()
    settings = atari_settings()
    if game not in roms.get_all_rom_ids():
        raise ValueError(f"unknown Atari game {task!r}; the paper's games: {', '.join(settings['paper_games'])}; "
                         f"every ALE game: {', '.join(known_games())}")
    env: gym.Env = AtariGame(
        game, seed=seed, frame_size=image_size or settings["frame_size"],
        action_repeat=action_repeat or settings["action_repeat"],
        noop_max=settings["noop_max"] if noop_max is None else noop_max,
        max_episode_frames=max_episode_frames or settings["max_episode_frames"],
        repeat_action_probability=settings["repeat_action_probability"],
        terminal_on_life_loss=(settings["terminal_on_life_loss"] if terminal_on_life_loss is None
                               else terminal_on_life_loss))
    env = FrameStack(env, frame_stack or settings["frame_stack"])
    env.action_space.seed(seed)
    return env
