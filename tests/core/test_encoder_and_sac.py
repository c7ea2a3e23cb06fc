from __future__ import annotations

import numpy as np
import pytest
import torch

from sslrl_core.config import EncoderConfig
from sslrl_core.encoder import PixelEncoder
from sslrl_core.sac import SACAgent
from tests.core.helpers import random_batch, tiny_agent_config


def test_encoder_matches_the_paper_shapes_and_parameter_count():
    enc = PixelEncoder((9, 84, 84), EncoderConfig())
    z = enc(torch.randint(0, 256, (2, 9, 84, 84), dtype=torch.uint8))
    assert z.shape == (2, 50) and z.dtype == torch.float32
    assert enc.trunk.out_dim == 32 * 35 * 35
    # 4 convs + fc + LayerNorm of the authors' encoder: 1,990,518 parameters.
    assert sum(p.numel() for p in enc.parameters()) == 1_990_518
    # LayerNorm output without tanh is not bounded to [-1, 1]; with tanh it is.
    tanh_enc = PixelEncoder((9, 84, 84), EncoderConfig(tanh=True))
    assert tanh_enc(torch.rand(4, 9, 84, 84)).abs().max() <= 1.0


def test_encoder_variants():
    res = PixelEncoder((9, 84, 84), EncoderConfig(arch="resnet"))
    assert res.trunk.out_dim == 32 * 39 * 39  # residual block keeps the 39x39 size of conv 2
    assert res(torch.rand(1, 9, 84, 84)).shape == (1, 50)
    extra = PixelEncoder((9, 84, 84), EncoderConfig(extra_layers=2))
    assert extra.repr_dim == 128 and extra(torch.rand(1, 9, 84, 84)).shape == (1, 128)


def test_conv_init_is_delta_orthogonal():
    enc = PixelEncoder((9, 84, 84), EncoderConfig())
    conv = enc.trunk.net[2].weight.detach()
    off_centre = conv.clone()
    off_centre[:, :, 1, 1] = 0
    assert torch.count_nonzero(off_centre) == 0
    centre = conv[:, :, 1, 1] / torch.nn.init.calculate_gain("relu")
    assert torch.allclose(centre @ centre.T, torch.eye(32), atol=1e-5)


def _agent(**extra) -> SACAgent:
    return SACAgent(tiny_agent_config(**extra), (9, 40, 40), action_dim=2, seed=0)


def test_actor_update_leaves_conv_weights_unchanged_and_trains_the_actor():
    agent = _agent()
    rng = np.random.default_rng(0)
    obs_view = agent.rl_aug(torch.from_numpy(random_batch(rng).obs))
    conv_before = [p.detach().clone() for p in agent.critic.encoder.trunk.parameters()]
    policy_before = [p.detach().clone() for p in agent.actor.own_parameters()]
    agent._update_actor_and_alpha(obs_view)
    for before, p in zip(conv_before, agent.critic.encoder.trunk.parameters(), strict=True):
        assert torch.equal(before, p)
    assert any(not torch.equal(b, p) for b, p in zip(policy_before, agent.actor.own_parameters(), strict=True))
    assert agent.actor.encoder.trunk is agent.critic.encoder.trunk  # tied conv layers


def test_target_networks_move_by_exactly_tau():
    agent = _agent()
    cfg = agent.cfg
    rng = np.random.default_rng(1)
    target_before = {k: v.clone() for k, v in agent.critic_target.state_dict().items()}
    agent.update(random_batch(rng))  # update 0: critic, actor and the target EMA
    online = agent.critic.state_dict()
    for key, new in agent.critic_target.state_dict().items():
        if not new.is_floating_point():
            continue
        tau = cfg.encoder_tau if key.startswith("encoder.") else cfg.critic_tau
        expected = target_before[key] + tau * (online[key] - target_before[key])
        assert torch.allclose(new, expected, atol=1e-6), key
    # Update 1 skips the target update (critic_target_update_freq = 2): the target stays put.
    frozen = {k: v.clone() for k, v in agent.critic_target.state_dict().items()}
    agent.update(random_batch(rng))
    for key, value in agent.critic_target.state_dict().items():
        assert torch.equal(value, frozen[key]), key


def test_drq_averages_over_k_and_m_views():
    agent = SACAgent(tiny_agent_config("drq", rl_aug={"kind": "shift", "out_size": 32, "pad": 2}),
                     (9, 40, 40), action_dim=2, seed=0)
    assert agent.cfg.drq_k == 2 and agent.cfg.drq_m == 2 and agent.cfg.encoder.tanh
    metrics = agent.update(random_batch(np.random.default_rng(2)))
    assert np.isfinite(metrics["train/critic_loss"])


def test_act_checks_observations_and_is_deterministic_in_eval():
    agent = _agent()
    obs = np.random.default_rng(3).integers(0, 256, (9, 40, 40), dtype=np.uint8)
    a1, a2 = agent.act(obs, eval_mode=True), agent.act(obs, eval_mode=True)
    assert a1.shape == (2,) and np.array_equal(a1, a2) and np.all(np.abs(a1) <= 1)
    with pytest.raises(ValueError, match="shape"):
        agent.act(np.zeros((3, 40, 40), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        agent.act(np.zeros((9, 40, 40), np.float32))


def test_state_dict_round_trip_gives_identical_updates():
    a, b = _agent(), _agent()
    rng = np.random.default_rng(4)
    a.update(random_batch(rng))
    b.load_state_dict(a.state_dict())
    torch.manual_seed(7)
    ma = a.update(random_batch(np.random.default_rng(5)))
    torch.manual_seed(7)
    mb = b.update(random_batch(np.random.default_rng(5)))
    assert ma == mb
