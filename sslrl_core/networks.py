"""SAC's actor and critic heads on the pixel encoder (shapes and init as in the authors' code)."""

from __future__ import annotations

import math

import torch
from torch import nn

from sslrl_core.encoder import PixelEncoder, weight_init


def mlp(in_dim: int, hidden_dim: int, out_dim: int, hidden_layers: int = 2) -> nn.Sequential:
    layers: list[nn.Module] = []
    dim = in_dim
    for _ in range(hidden_layers):
        layers += [nn.Linear(dim, hidden_dim), nn.ReLU()]
        dim = hidden_dim
    layers.append(nn.Linear(dim, out_dim))
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """Tanh-squashed Gaussian policy. Its encoder shares the critic's conv trunk and owns its head."""

    def __init__(self, encoder: PixelEncoder, action_dim: int, hidden_dim: int,
                 log_std_min: float, log_std_max: float) -> None:
        super().__init__()
        self.encoder = encoder
        self.policy = mlp(encoder.repr_dim, hidden_dim, 2 * action_dim)
        self.policy.apply(weight_init)
        self.log_std_min = log_std_min
        self.log_std_max = log_std_max

    def own_parameters(self) -> list[nn.Parameter]:
        """Everything but the shared conv trunk: what the actor optimiser updates."""
        return self.encoder.head_parameters() + list(self.policy.parameters())

    def from_trunk(self, h: torch.Tensor, deterministic: bool = False
                   ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(action, log_prob, log_std) from conv features ``h``."""
        mu, log_std = self.policy(self.encoder.head(h)).chunk(2, dim=-1)
        # Squash log_std into [min, max] smoothly, as the authors do.
        log_std = torch.tanh(log_std)
        log_std = self.log_std_min + 0.5 * (self.log_std_max - self.log_std_min) * (log_std + 1)
        if deterministic:
            pi = mu
            noise = torch.zeros_like(mu)
        else:
            noise = torch.randn_like(mu)
            pi = mu + noise * log_std.exp()
        log_prob = (-0.5 * noise.pow(2) - log_std).sum(-1, keepdim=True) - 0.5 * math.log(2 * math.pi) * mu.shape[-1]
        action = torch.tanh(pi)
        log_prob = log_prob - torch.log(torch.relu(1 - action.pow(2)) + 1e-6).sum(-1, keepdim=True)
        return action, log_prob, log_std

    def forward(self, obs: torch.Tensor, deterministic: bool = False, detach_trunk: bool = False):
        h = self.encoder.trunk(obs)
        return self.from_trunk(h.detach() if detach_trunk else h, deterministic)


class Critic(nn.Module):
    """Two Q heads on one encoder."""

    def __init__(self, encoder: PixelEncoder, action_dim: int, hidden_dim: int) -> None:
        super().__init__()
        self.encoder = encoder
        self.q1 = mlp(encoder.repr_dim + action_dim, hidden_dim, 1)
        self.q2 = mlp(encoder.repr_dim + action_dim, hidden_dim, 1)
        self.q1.apply(weight_init)
        self.q2.apply(weight_init)

    def from_features(self, z: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        za = torch.cat([z, action], dim=-1)
        return self.q1(za), self.q2(za)

    def from_trunk(self, h: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.from_features(self.encoder.head(h), action)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.from_features(self.encoder(obs), action)
