"""Each representation metric on small synthetic data equals a hand computation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from sslrl_core.analysis import (
    correlation_table,
    diversity,
    dynamic_awareness,
    encode,
    orthogonality,
    pearson,
    state_prediction_mse,
    state_values,
)
from sslrl_core.config import load_agent_config
from sslrl_core.sac import SACAgent

t = torch.tensor


def test_dynamic_awareness_by_hand():
    phi = t([[0.0, 0.0], [3.0, 4.0], [6.0, 8.0]])
    phi_next = t([[0.0, 1.0], [3.0, 4.0], [6.0, 8.0]])
    # partners j = 1, 2, 0: distances 5 + 5 + 10 = 20; to the next states 1 + 0 + 0 = 1
    assert dynamic_awareness(phi, phi_next, partner=t([1, 2, 0])) == pytest.approx((20 - 1) / 20)


def test_orthogonality_by_hand():
    phi = t([[1.0, 0.0], [0.0, 2.0], [3.0, 3.0]])
    # |cos| of the pairs (0,1), (0,2), (1,2): 0, 1/sqrt(2), 1/sqrt(2)
    assert orthogonality(phi) == pytest.approx(1 - 2 / (3 * 2) * math.sqrt(2))


def test_diversity_by_hand():
    phi, values = t([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), t([0.0, 2.0, 1.0])
    # max d_s = 2, max d_v = 2; ordered pairs (i != j), normalised: (d_v, d_s) = (1, .5), (.5, 1), (.5, .5)
    ratios = [min(1 / (0.5 + 0.01), 1), min(0.5 / (1 + 0.01), 1), min(0.5 / (0.5 + 0.01), 1)]
    assert diversity(phi, values) == pytest.approx(1 - 2 * sum(ratios) / 9)
    assert diversity(phi, t([1.0, 1.0, 1.0])) == 1.0  # equal values: every ratio is 0


def test_blockwise_sums_equal_the_full_matrices():
    rng = np.random.default_rng(0)
    phi = rng.normal(size=(2100, 5))  # more rows than one block
    values = rng.normal(size=2100)
    unit = phi / np.linalg.norm(phi, axis=1, keepdims=True)
    cos = np.abs(unit @ unit.T)
    expected_orth = 1 - (cos.sum() - np.trace(cos)) / (2100 * 2099)
    ds = np.linalg.norm(phi[:, None] - phi[None], axis=2)
    dv = np.abs(values[:, None] - values[None])
    expected_div = 1 - np.minimum((dv / dv.max()) / (ds / ds.max() + 1e-2), 1).mean()
    assert orthogonality(torch.from_numpy(phi)) == pytest.approx(expected_orth, rel=1e-9)
    assert diversity(torch.from_numpy(phi), torch.from_numpy(values)) == pytest.approx(expected_div, rel=1e-9)


def test_pearson_and_correlation_table_by_hand():
    # x - mean = (-1, 0, 1); y - mean = (-7/3, -1/3, 8/3): r = 5 / sqrt(2 * 114 / 9)
    assert pearson([1, 2, 3], [2, 4, 7]) == pytest.approx(5 / math.sqrt(2 * 114 / 9))
    records = [{"score": s, "prediction_mse": m, "orthogonality": o}
               for s, m, o in [(1, 3.0, 0.1), (2, 2.0, 0.2), (3, 1.0, 0.4)]]
    table = correlation_table(records)
    assert table["prediction_mse"] == pytest.approx(-1.0)
    assert table["orthogonality"] == pytest.approx(pearson([1, 2, 3], [0.1, 0.2, 0.4]))
    assert "diversity" not in table


def test_state_prediction_mse_learns_a_linear_state_and_is_seeded():
    gen = torch.Generator().manual_seed(0)
    phi = torch.randn(600, 8, generator=gen)
    state = phi @ torch.randn(8, 3, generator=gen)
    args = (phi[:500], state[:500], phi[500:], state[500:])
    mse = state_prediction_mse(*args, hidden_dim=64, epochs=40, batch_size=64)
    assert mse < 0.1 * float(state[500:].var())
    assert mse == state_prediction_mse(*args, hidden_dim=64, epochs=40, batch_size=64)


def test_agent_features_and_values():
    cfg = load_agent_config("sac-aug-100", {"hidden_dim": 32, "rl_aug": {"out_size": 32, "magnitude": 40},
                                            "ssl_aug": {"out_size": 32, "magnitude": 40}})
    agent = SACAgent(cfg, (9, 40, 40), 1)
    obs = np.random.default_rng(0).integers(0, 256, (5, 9, 40, 40), dtype=np.uint8)
    phi = encode(agent, obs, batch_size=2)
    assert phi.shape == (5, cfg.encoder.feature_dim)
    values = state_values(agent, obs, phi, num_action_samples=8)
    with torch.no_grad():  # V is a max over candidates that include the deterministic policy action
        x = agent.rl_aug.eval_view(torch.from_numpy(obs)).float() / 255
        q1, q2 = agent.critic.from_features(phi, agent.actor(x, deterministic=True)[0])
    assert values.shape == (5,) and torch.all(values >= torch.min(q1, q2)[:, 0] - 1e-6)
