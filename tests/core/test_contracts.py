"""Contracts, parametrised over everything registered: every preset builds and takes one update through the Agent
verbs; every env family meets the pixel env contract; every public name of ``sslrl_core`` resolves."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import sslrl_core
from sslrl_core.agents import build_agent
from sslrl_core.config import available_agents, load_agent_config
from sslrl_core.protocols import Agent, check_pixel_env

PRESETS = available_agents()


def _frame_size(cfg) -> int:
    """The stored frame a preset's augmentations expect: its largest centre-crop magnitude (or output size)."""
    sizes = [84]
    for aug in (cfg.rl_aug, cfg.ssl_aug):
        sizes.append(aug.out_size)
        if aug.magnitude is not None:
            sizes.append(aug.magnitude)
    return max(sizes)


@pytest.mark.slow
@pytest.mark.parametrize("preset", PRESETS)
def test_every_preset_builds_and_updates_through_the_agent_verbs(preset):
    base = load_agent_config(preset)
    cfg = load_agent_config(preset, {"hidden_dim": 16, "batch_size": 4})
    size = _frame_size(cfg)
    continuous = base.algo in ("sac", "state-sac")
    frames = 1 if continuous else 4
    channels = 3 * frames if base.algo == "sac" else frames
    if base.algo == "state-sac":
        obs_space = gym.spaces.Box(-np.inf, np.inf, (6,), np.float32)
    else:
        obs_space = gym.spaces.Box(0, 255, (channels, size, size), np.uint8)
    action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32) if continuous else gym.spaces.Discrete(3)
    agent = build_agent(cfg, obs_space, action_space, torch.device("cpu"), frame_stack=frames, seed=0)
    assert isinstance(agent, Agent)

    rng = np.random.default_rng(0)
    replay = agent.make_replay(64)

    def observation():
        if base.algo == "state-sac":
            return rng.normal(size=obs_space.shape).astype(np.float32)
        return rng.integers(0, 256, obs_space.shape, dtype=np.uint8)

    obs = observation()
    replay.add_reset(obs)
    for t in range(24):
        action = agent.random_action(rng)
        obs = observation()
        replay.add(action, float(rng.normal()), obs, False, t == 23)
    action = agent.act(obs, step=0, eval_mode=True)
    assert action_space.contains(np.asarray(action, dtype=action_space.dtype) if continuous else int(action))
    metrics = agent.train_step(replay, rng, step=1)
    assert metrics, f"{preset}: an update returned no metrics"
    assert all(np.isfinite(float(v)) for v in metrics.values()), metrics
    if cfg.ssl:
        assert any("ssl" in key for key in metrics), f"{preset} has SSL losses but logs none: {sorted(metrics)}"
    state = agent.state_dict()
    agent.load_state_dict(state)


def _dmc():
    from sim_twin.dmc import make_env

    return make_env("cartpole-swingup", seed=0, image_size=32, fast_render=True)


def _twin():
    from sim_twin.reacher_env import make_env

    return make_env("reacher", seed=0, image_size=32, fast_render=True)


def _atari():
    from sslrl.atari import make_env

    return make_env("pong", seed=0, image_size=32)


@pytest.mark.parametrize("make", [_dmc, _twin, _atari], ids=["dmc", "twin", "atari"])
def test_every_env_family_meets_the_pixel_env_contract(make):
    env = make()
    try:
        assert check_pixel_env(env) == []
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert np.isfinite(reward) and isinstance(terminated, bool) and isinstance(truncated, bool)
    finally:
        env.close()


def test_the_env_registry_names_every_family_the_contract_test_covers():
    from sslrl.envs import ENV_FAMILIES

    assert set(ENV_FAMILIES) == {"dmc", "twin", "atari"}


def test_the_contract_check_names_what_is_missing():
    class Bare(gym.Env):
        observation_space = gym.spaces.Box(0, 1, (3, 8, 8), np.float32)
        action_space = gym.spaces.Box(-2.0, 2.0, (1,), np.float32)

    problems = check_pixel_env(Bare())
    text = "; ".join(problems)
    assert "uint8" in text and "frame_stack" in text and "action_repeat" in text and "[-1, 1]" in text


@pytest.mark.parametrize("name", sslrl_core.__all__)
def test_every_public_name_resolves(name):
    assert getattr(sslrl_core, name) is not None
