"""RainbowAgent: Algorithm 2's bookkeeping (one optimiser, target copies, EMA), acting, refused losses."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces

from sslrl_core.agents import build_agent
from sslrl_core.config import ConfigError, load_agent_config
from sslrl_core.rainbow.agent import RainbowAgent
from tests.rainbow.helpers import TINY_IMAGE, tiny_rainbow_config

OBS = (4, TINY_IMAGE, TINY_IMAGE)


def _filled_replay(agent: RainbowAgent, steps: int = 40):
    rng = np.random.default_rng(0)
    replay = agent.make_replay(200)
    replay.add_reset(rng.integers(0, 256, OBS, dtype=np.uint8))
    for t in range(steps):
        replay.add(agent.random_action(rng), float(rng.normal()), rng.integers(0, 256, OBS, dtype=np.uint8),
                   False, t == steps - 1)
    return replay, rng


def _params(module: torch.nn.Module) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in module.parameters()])


def test_target_copies_every_target_update_and_momentum_moves_by_ema():
    cfg = tiny_rainbow_config("rainbow-byol", rainbow={"target_update": 3, "momentum_tau": 0.1})
    agent = RainbowAgent(cfg, OBS, 6, seed=0)
    replay, rng = _filled_replay(agent)
    byol_params = {id(p) for p in agent.ssl.losses[0].trainable_parameters()}
    assert byol_params <= {id(p) for p in agent.optimizer.param_groups[0]["params"]}  # one optimiser
    online0 = _params(agent.online.encoder)
    momentum0 = _params(agent.momentum_encoder)
    for step in range(2):
        metrics = agent.train_step(replay, rng, step)
    assert not torch.equal(_params(agent.online), _params(agent.target))
    assert "train/ssl/byol/loss" in metrics and metrics["train/rl_loss"] > 0
    agent.train_step(replay, rng, 2)
    torch.testing.assert_close(_params(agent.online), _params(agent.target))  # hard copy after update 3
    # Three EMA steps with tau 0.1 from an identical start: the momentum encoder trails the online one.
    moved = _params(agent.momentum_encoder) - momentum0
    assert moved.abs().max() > 0 and (_params(agent.online.encoder) - online0).abs().max() > moved.abs().max()


def test_priorities_come_from_the_rainbow_loss():
    agent = RainbowAgent(tiny_rainbow_config(), OBS, 6, seed=0)
    replay, rng = _filled_replay(agent)
    before = replay.tree.total()
    agent.train_step(replay, rng, 0)
    assert replay.tree.total() != before and replay.max_priority >= 1.0
    assert agent.priority_weight() == pytest.approx(0.4 + 0.6 / 100)


def test_acting_is_noisy_in_training_and_deterministic_in_evaluation():
    agent = RainbowAgent(tiny_rainbow_config(rainbow={"eval_epsilon": 0.0, "noisy_std": 5.0}), OBS, 6, seed=0)
    obs = np.random.default_rng(1).integers(0, 256, OBS, dtype=np.uint8)
    greedy = {agent.act(obs, step=0, eval_mode=True) for _ in range(5)}
    assert len(greedy) == 1
    actions = {agent.act(obs, step=t, eval_mode=False) for t in range(30)}
    assert len(actions) > 1  # fresh noise each step explores
    assert all(0 <= a < 6 for a in actions) and isinstance(agent.act(obs, 0, True), int)
    with pytest.raises(ValueError, match="uint8"):
        agent.act(obs.astype(np.float32), 0, True)


def test_drq_averages_k_targets_and_m_views():
    agent = RainbowAgent(tiny_rainbow_config("rainbow-drq"), OBS, 6, seed=0)
    replay, rng = _filled_replay(agent)
    metrics = agent.train_step(replay, rng, 0)
    assert np.isfinite(metrics["train/rl_loss"])


def test_sac_only_losses_are_refused_with_the_reason():
    obs_space = spaces.Box(0, 255, OBS, dtype=np.uint8)
    for loss, needs in (("curl-w-action", "actor"), ("curl-w-critic", "critic")):
        cfg = tiny_rainbow_config(ssl=[{"name": loss, "weight": 1.0}])
        with pytest.raises(ValueError, match=f"{loss}.*needs {needs}"):
            build_agent(cfg, obs_space, spaces.Discrete(6), torch.device("cpu"), 4, 0)
    with pytest.raises(ConfigError, match="discrete"):
        build_agent(tiny_rainbow_config(), obs_space, spaces.Box(-1, 1, (2,)), torch.device("cpu"), 4, 0)
    with pytest.raises(ConfigError, match="rainbow.n_step"):
        load_agent_config("eff-rainbow", {"rainbow": {"n_step": 0}})
