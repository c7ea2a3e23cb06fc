"""The categorical (C51) projection of a shifted and scaled return distribution onto a fixed support."""

from __future__ import annotations

import torch


def make_support(v_min: float, v_max: float, atoms: int, device: torch.device | str = "cpu") -> torch.Tensor:
    if atoms < 2 or not v_min < v_max:
        raise ValueError(f"a C51 support needs atoms >= 2 and v_min < v_max, got {atoms}, [{v_min}, {v_max}]")
    return torch.linspace(v_min, v_max, atoms, device=device)


def project_distribution(next_probs: torch.Tensor, returns: torch.Tensor, bootstrap: torch.Tensor,
                         support: torch.Tensor) -> torch.Tensor:
    """Project R + bootstrap * z (probabilities ``next_probs`` on ``support``) back onto ``support``.

    next_probs: (B, atoms); returns and bootstrap (the discount gamma^n, 0 at terminals): (B,).
    Each shifted atom's mass is split between its two neighbours in proportion to closeness; atoms
    outside [v_min, v_max] are clamped to the ends. When the shifted atom lands exactly on a support
    point the floor and ceil coincide; moving one of them (Kaixhin's trick) keeps all its mass there.
    """
    atoms = support.shape[0]
    v_min, v_max = float(support[0]), float(support[-1])
    delta_z = (v_max - v_min) / (atoms - 1)
    tz = (returns[:, None] + bootstrap[:, None] * support[None, :]).clamp(v_min, v_max)
    b = (tz - v_min) / delta_z
    lower, upper = b.floor().long(), b.ceil().long()
    lower[(upper > 0) & (lower == upper)] -= 1
    upper[(lower < atoms - 1) & (lower == upper)] += 1
    projected = torch.zeros_like(next_probs)
    projected.scatter_add_(1, lower, next_probs * (upper.float() - b))
    projected.scatter_add_(1, upper, next_probs * (b - lower.float()))
    return projected
