"""State SAC scales a bounded state space onto [-1, 1] (the twin reacher's positions in metres barely move its
inputs otherwise), leaves an unbounded one (DMC's) as it is, and keeps its checkpoints free of the bounds."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from sslrl_core.agents import build_agent
from sslrl_core.config import load_agent_config
from sslrl_core.state_sac import BoundsScaler, IdentityEncoder, finite_bounds

SMALL = {"hidden_dim": 16, "batch_size": 8}


def _agent(space: gym.spaces.Box):
    cfg = load_agent_config("state-sac", SMALL)
    action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    return build_agent(cfg, space, action_space, torch.device("cpu"), frame_stack=1, seed=0)


def test_a_bounded_state_space_is_scaled_onto_minus_one_to_one():
    low, high = np.array([0.14, -0.13, 0.01], np.float32), np.array([0.30, 0.13, 0.16], np.float32)
    agent = _agent(gym.spaces.Box(low, high, dtype=np.float32))
    for encoder in (agent.actor.encoder, agent.critic.encoder, agent.critic_target.encoder):
        assert isinstance(encoder, BoundsScaler)
    scaled = agent.actor.encoder(torch.from_numpy(np.stack([low, high, (low + high) / 2])))
    np.testing.assert_allclose(scaled.numpy(), [[-1, -1, -1], [1, 1, 1], [0, 0, 0]], atol=1e-6)
    assert not any("centre" in k or "half_range" in k for k in agent.actor.state_dict())  # not in a checkpoint


def test_an_unbounded_state_space_is_fed_as_it_is():
    agent = _agent(gym.spaces.Box(-np.inf, np.inf, (3,), np.float32))
    assert type(agent.actor.encoder) is IdentityEncoder
    x = torch.tensor([[0.2, -0.1, 5.0]])
    assert torch.equal(agent.actor.encoder(x), x)
    assert finite_bounds(gym.spaces.Box(np.array([0.0, -np.inf]), np.array([1.0, 1.0]))) is None


def test_degenerate_bounds_are_refused():
    with pytest.raises(ValueError, match="high > low"):
        BoundsScaler(np.zeros(2), np.array([1.0, 0.0]))


def test_the_twin_reachers_state_lies_inside_its_declared_bounds():
    from sim_twin.reacher_env import make_env

    env = make_env("reacher", seed=3, obs_mode="state")
    try:
        obs, _ = env.reset(seed=3)
        rng = np.random.default_rng(3)
        for _ in range(60):  # random moves push the tip against the move box's walls
            assert env.observation_space.contains(obs), (obs, env.observation_space)
            obs, *_ = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
    finally:
        env.close()
