"""The categorical projection against hand-computed cases."""

from __future__ import annotations

import pytest
import torch

from sslrl_core.rainbow.distributional import make_support, project_distribution


def test_projection_matches_a_hand_computed_case():
    # Support {-1, 0, 1}; R = 0.25, gamma^n = 0.5: the atoms move to -0.25, 0.25, 0.75 and split their mass
    # between neighbours: 0.2 -> (0.05, 0.15, 0), 0.3 -> (0, 0.225, 0.075), 0.5 -> (0, 0.125, 0.375).
    support = make_support(-1.0, 1.0, 3)
    probs = torch.tensor([[0.2, 0.3, 0.5]])
    out = project_distribution(probs, torch.tensor([0.25]), torch.tensor([0.5]), support)
    torch.testing.assert_close(out, torch.tensor([[0.05, 0.5, 0.45]]))


def test_terminal_returns_land_on_their_atoms_and_clamp_at_the_ends():
    support = make_support(-1.0, 1.0, 3)
    probs = torch.tensor([[0.2, 0.3, 0.5]]).repeat(4, 1)
    returns = torch.tensor([0.0, 1.0, -5.0, 2.0])  # on an atom, on the top atom, below and above the support
    out = project_distribution(probs, returns, torch.zeros(4), support)
    expected = torch.tensor([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    torch.testing.assert_close(out, expected)


def test_projection_keeps_mass_and_the_mean_inside_the_support():
    torch.manual_seed(0)
    support = make_support(-10.0, 10.0, 51)
    probs = torch.softmax(torch.randn(64, 51), dim=1)
    returns = torch.empty(64).uniform_(-3, 3)
    bootstrap = torch.full((64,), 0.5)  # |R| + 0.5 * 10 < 10: no atom is clamped
    out = project_distribution(probs, returns, bootstrap, support)
    torch.testing.assert_close(out.sum(1), torch.ones(64))
    assert (out >= 0).all()
    # Without clamping the projection preserves the mean exactly: E[R + g z] = R + g E[z].
    torch.testing.assert_close((out * support).sum(1), returns + bootstrap * (probs * support).sum(1))


def test_support_is_checked():
    with pytest.raises(ValueError, match="atoms"):
        make_support(1.0, -1.0, 51)
