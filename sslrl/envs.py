"""Environment families by prefix: ``dmc:cheetah-run``, ``twin:reacher``. One line per family."""

from __future__ import annotations

import importlib
from collections.abc import Callable

import gymnasium as gym

from sslrl_core.config import TrainConfig
from sslrl_core.protocols import require_pixel_env

ENV_FAMILIES: dict[str, str] = {
    "dmc": "sim_twin.dmc:make_env",
    "twin": "sim_twin.reacher_env:make_env",
    "atari": "sslrl.atari:make_env",
}


def split_env_name(name: str) -> tuple[str, str]:
    if ":" not in name:
        raise ValueError(f"environment {name!r} must be FAMILY:TASK, e.g. dmc:cheetah-run; "
                         f"families: {', '.join(sorted(ENV_FAMILIES))}")
    family, task = name.split(":", 1)
    if family not in ENV_FAMILIES:
        raise ValueError(f"unknown environment family {family!r} in {name!r}; known: {', '.join(sorted(ENV_FAMILIES))}")
    return family, task


def family_factory(family: str) -> Callable[..., gym.Env]:
    module_name, fn_name = ENV_FAMILIES[family].split(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"environment family {family!r} is not available: {exc}") from exc
    return getattr(module, fn_name)


def env_factory(cfg: TrainConfig) -> Callable[[int], gym.Env]:
    """A ``seed -> env`` factory for the workspace; fails early on an unknown family or task."""
    family, task = split_env_name(cfg.env)
    make = family_factory(family)

    def build(seed: int) -> gym.Env:
        options = {"image_size": cfg.image_size, "frame_stack": cfg.frame_stack, "action_repeat": cfg.action_repeat}
        # Unset options are left to the family, which knows its own defaults (config/envs/*.yaml).
        kwargs = {k: v for k, v in options.items() if v is not None}
        env = make(task, seed=seed, fast_render=cfg.fast_render, **kwargs, **cfg.env_kwargs)
        require_pixel_env(env, cfg.env)
        return env

    return build
