"""Contract suite over every registered SSL loss, plus the combination rules of the paper."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sslrl_core.config import ConfigError
from sslrl_core.losses import LOSSES, LossSpec
from sslrl_core.losses.base import SSLContext
from sslrl_core.losses.combination import effective_weight
from sslrl_core.losses.context import CONTEXT_TASKS
from sslrl_core.sac import SACAgent
from tests.core.helpers import random_batch, tiny_agent_config

OBS = (9, 40, 40)


def _agent(ssl, **extra) -> SACAgent:
    return SACAgent(tiny_agent_config(ssl=ssl, **extra), OBS, action_dim=2, seed=0)


def _context(agent: SACAgent, seed: int = 0) -> SSLContext:
    b = random_batch(np.random.default_rng(seed))
    obs, next_obs = torch.from_numpy(b.obs), torch.from_numpy(b.next_obs)
    views = {"obs_rl": lambda: agent._prep(agent.rl_aug(obs)),
             "next_obs_rl": lambda: agent._prep(agent.rl_aug(next_obs)),
             "obs_ssl": lambda: agent._prep(agent.ssl_aug(obs)),
             "next_obs_ssl": lambda: agent._prep(agent.ssl_aug(next_obs))}
    return SSLContext(views=views, encoder=agent.ssl_encoder, momentum_encoder=agent.ssl_momentum_encoder,
                      action=torch.from_numpy(b.action), reward=torch.from_numpy(b.reward),
                      not_done=torch.from_numpy(b.not_done), actor=agent.actor, critic=agent.critic,
                      critic_target=agent.critic_target)


@pytest.fixture(params=sorted(LOSSES))
def loss_name(request):
    return request.param


def test_loss_is_finite_and_gradients_flow_where_they_should(loss_name):
    agent = _agent([{"name": loss_name, "weight": 1.0}])
    ctx = _context(agent)
    total, metrics = agent.ssl(ctx)
    assert total.dim() == 0 and torch.isfinite(total), metrics
    total.backward()
    enc_grads = [p.grad for p in agent.critic.encoder.parameters() if p.grad is not None]
    assert enc_grads and any(g.abs().sum() > 0 for g in enc_grads), "no gradient reached the online encoder"
    loss = agent.ssl.losses[0]
    own = loss.trainable_parameters()
    assert own and any(p.grad is not None and p.grad.abs().sum() > 0 for p in own), "its own head got no gradient"
    momentum = [p for _, target, _ in loss.momentum_pairs() for p in target.parameters()]
    assert all(p.grad is None for p in momentum), "a momentum copy received gradients"
    assert all(p.grad is None for p in agent.critic_target.parameters()), "the momentum encoder received gradients"
    for key, latent in ctx._latents.items():
        if key[0] in ("momentum", "online_sg"):
            assert not latent.requires_grad, f"stop-gradient latent {key} carries a graph"


WITH_MOMENTUM = sorted(n for n, cls in LOSSES.items() if cls(LossSpec(repr_dim=8, action_dim=2)).momentum_pairs())


def test_byol_and_dino_own_momentum_heads():
    assert WITH_MOMENTUM == ["byol", "dino"]  # CURL's key encoder is SAC's target encoder, not a copy of its own


@pytest.mark.parametrize("loss_name", WITH_MOMENTUM)
def test_momentum_copies_move_by_their_rate(loss_name):
    agent = _agent([{"name": loss_name, "weight": 1.0}])
    loss = agent.ssl.losses[0]
    pairs = loss.momentum_pairs()
    with torch.no_grad():
        for online, _, _ in pairs:
            for p in online.parameters():
                p.add_(torch.randn_like(p))
    before = [[p.clone() for p in target.parameters()] for _, target, _ in pairs]
    loss.update_momentum()
    for (online, target, tau), old in zip(pairs, before, strict=True):
        assert tau == agent.cfg.encoder_tau
        for p, tp, o in zip(online.parameters(), target.parameters(), old, strict=True):
            assert torch.allclose(tp, o + tau * (p - o), atol=1e-6)


def test_dino_centre_updates_with_the_teacher_mean():
    agent = _agent([{"name": "dino", "weight": 1.0}])
    dino = agent.ssl.losses[0]
    ctx = _context(agent)
    assert torch.count_nonzero(dino.center) == 0
    dino(ctx)
    with torch.no_grad():
        teacher = dino.projector_momentum(torch.cat([ctx.z_momentum("obs_ssl"), ctx.z_momentum("obs_rl")]))
    assert torch.allclose(dino.center, 0.1 * teacher.mean(0, keepdim=True), atol=1e-6)


def _params_after_update(agent: SACAgent) -> dict[str, torch.Tensor]:
    torch.manual_seed(11)
    agent.update(random_batch(np.random.default_rng(3)))
    agent.update(random_batch(np.random.default_rng(4)))
    return {k: v.clone() for k, v in agent.critic.state_dict().items()}


def test_one_weight_on_and_the_rest_off_equals_the_single_loss():
    torch.manual_seed(0)
    single = _params_after_update(_agent([{"name": "predict-fr-balanced", "weight": 1.0}]))
    torch.manual_seed(0)
    combo = _params_after_update(_agent([{"name": "curl", "weight": 0.0},
                                         {"name": "predict-fr-balanced", "weight": 1.0},
                                         {"name": "dino", "weight": 0.0}, {"name": "ae", "weight": 0.0}]))
    assert all(torch.equal(single[k], combo[k]) for k in single)
    torch.manual_seed(0)
    logs = _params_after_update(_agent([{"name": "curl", "weight": -4.0},
                                        {"name": "predict-fr-balanced", "weight": 0.0}], ssl_weight_scale="log10"))
    assert all(torch.equal(single[k], logs[k]) for k in single)  # log10 0 is weight 1, -4 is off


def test_all_weights_zero_is_exactly_sac_with_augmentation():
    torch.manual_seed(0)
    plain = _params_after_update(_agent([]))
    torch.manual_seed(0)
    zeros = _params_after_update(_agent([{"name": n, "weight": 0.0} for n in ("curl", "byol", "rotation-cls", "ae")]))
    assert all(torch.equal(plain[k], zeros[k]) for k in plain)
    torch.manual_seed(0)
    active = _params_after_update(_agent([{"name": "curl", "weight": 1.0}]))
    assert any(not torch.equal(plain[k], active[k]) for k in plain)  # and a live loss does change the encoder


@pytest.mark.parametrize("base", [n for n, (_, t) in CONTEXT_TASKS.items() if len(t) == 2])
def test_balanced_and_plain_variants_differ_as_the_paper_says(base):
    torch.manual_seed(0)
    plain_agent = _agent([{"name": base, "weight": 1.0}])
    plain = plain_agent.ssl.losses[0]
    balanced = LOSSES[f"{base}-balanced"](plain.spec)
    balanced.load_state_dict(plain.state_dict())  # same heads: only the averaging differs
    ctx = _context(plain_agent)
    per_target = plain.target_losses(ctx)
    (la, na), (lb, nb) = per_target.values()
    plain_value = plain(ctx)["loss"]
    balanced_value = balanced(ctx)["loss"]
    # Plain: the mean over all output elements; Balanced: the mean of the per-target means.
    assert torch.allclose(plain_value, (la * na + lb * nb) / (na + nb), atol=1e-6)
    assert torch.allclose(balanced_value, (la + lb) / 2, atol=1e-6)
    assert not torch.allclose(plain_value, balanced_value)


def test_mae_masks_half_of_the_patches_and_scores_only_them():
    agent = _agent([{"name": "mae", "weight": 1.0}])
    mae = agent.ssl.losses[0]
    mask = mae.patch_mask(4, 32, torch.device("cpu"))
    assert mask.shape == (4, 1, 32, 32)
    assert torch.all(mask.mean(dim=(1, 2, 3)) == 0.5)
    blocks = mask[0, 0].view(8, 4, 8, 4)
    assert torch.all(blocks.amin(dim=(1, 3)) == blocks.amax(dim=(1, 3)))  # whole 4x4 patches


def test_effective_weights():
    assert effective_weight(0.5, "linear") == 0.5
    assert effective_weight(-4.0, "log10") == 0.0 and effective_weight(-4.5, "log10") == 0.0
    assert effective_weight(0.103, "log10") == pytest.approx(10 ** 0.103)


def test_unknown_loss_name_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown SSL loss 'cpc'.*known losses"):
        _agent([{"name": "cpc", "weight": 1.0}])


def test_negative_linear_weight_is_refused():
    with pytest.raises(ConfigError, match="negative linear weight"):
        tiny_agent_config(ssl=[{"name": "curl", "weight": -0.5}])


def test_a_loss_that_needs_actions_is_refused_where_there_are_none():
    spec = LossSpec(repr_dim=50, action_dim=2, provides=frozenset({"next_obs", "reward"}))
    with pytest.raises(ValueError, match="needs action"):
        LOSSES["predict-fr"](spec)
    LOSSES["rotation-cls"](spec)  # an image-only loss is fine there


def test_discrete_actions_use_cross_entropy():
    spec = LossSpec(repr_dim=16, action_dim=5, discrete_actions=True)
    loss = LOSSES["extract-a"](spec, hidden_dim=32, embed_dim=32)
    z = torch.randn(6, 16, requires_grad=True)
    ctx = SSLContext(views={}, encoder=None, momentum_encoder=None, action=torch.tensor([0, 1, 2, 3, 4, 0]),
                     reward=torch.zeros(6, 1))
    ctx._latents[("online", "obs_rl")] = z
    ctx._latents[("online_sg", "next_obs_rl")] = torch.randn(6, 16)
    value = loss(ctx)["loss"]
    assert torch.isfinite(value) and value > 0
