"""Data-efficient Rainbow networks: the two-conv encoder, factorised noisy layers and the dueling C51 head.

The encoder is the ``data-efficient`` architecture of curl_rainbow / elo-rainbow: Conv(C->32, k5, s5), ReLU,
Conv(32->64, k5, s5), ReLU, flattened (64 x 3 x 3 = 576 features on 84 x 84 frames). Every SSL head reads
these conv features, so ``repr_dim`` is their size. The head is a dueling pair of two-layer noisy MLPs
whose outputs are the log-probabilities of ``atoms`` returns per action (C51).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


class DataEfficientEncoder(nn.Module):
    """Two strided convs; takes uint8 pixels or floats already scaled to [0, 1]."""

    def __init__(self, obs_shape: tuple[int, int, int], channels: tuple[int, int] = (32, 64)) -> None:
        super().__init__()
        in_channels, height, width = obs_shape
        self.convs = nn.Sequential(
            nn.Conv2d(in_channels, channels[0], 5, stride=5, padding=0), nn.ReLU(),
            nn.Conv2d(channels[0], channels[1], 5, stride=5, padding=0), nn.ReLU(),
        )
        with torch.no_grad():
            out = self.convs(torch.zeros(1, in_channels, height, width))
        if out.numel() == 0:
            raise ValueError(f"frames of {height}x{width} are too small for two 5x5 stride-5 convs (need >= 25)")
        self.repr_dim = int(out.numel())
        self.out_shape = tuple(out.shape[1:])

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = obs.float() / 255.0 if obs.dtype == torch.uint8 else obs
        return self.convs(x).flatten(1)


class NoisyLinear(nn.Module):
    """Factorised Gaussian noisy layer (Fortunato et al.), initialised as in Kaixhin's Rainbow.

    In training mode the weights are mu + sigma * eps with the noise held in buffers: the output changes
    only when ``reset_noise`` draws new noise. In eval mode the layer uses mu alone (deterministic).
    """

    def __init__(self, in_features: int, out_features: int, std_init: float = 0.1) -> None:
        super().__init__()
        self.in_features = in_features
        self.out_features = out_features
        self.std_init = std_init
        self.weight_mu = nn.Parameter(torch.empty(out_features, in_features))
        self.weight_sigma = nn.Parameter(torch.empty(out_features, in_features))
        self.bias_mu = nn.Parameter(torch.empty(out_features))
        self.bias_sigma = nn.Parameter(torch.empty(out_features))
        self.register_buffer("weight_epsilon", torch.zeros(out_features, in_features))
        self.register_buffer("bias_epsilon", torch.zeros(out_features))
        bound = 1.0 / math.sqrt(in_features)
        nn.init.uniform_(self.weight_mu, -bound, bound)
        nn.init.uniform_(self.bias_mu, -bound, bound)
        nn.init.constant_(self.weight_sigma, std_init / math.sqrt(in_features))
        nn.init.constant_(self.bias_sigma, std_init / math.sqrt(out_features))

    @staticmethod
    def _scaled_noise(size: int, generator: torch.Generator | None) -> torch.Tensor:
        x = torch.randn(size, generator=generator)
        return x.sign() * x.abs().sqrt()

    @torch.no_grad()
    def reset_noise(self, generator: torch.Generator | None = None) -> None:
        """Draw new factorised noise (on CPU, from ``generator``, so runs are reproducible on any device)."""
        eps_in = self._scaled_noise(self.in_features, generator)
        eps_out = self._scaled_noise(self.out_features, generator)
        self.weight_epsilon.copy_(torch.outer(eps_out, eps_in))
        self.bias_epsilon.copy_(eps_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.training:
            weight = self.weight_mu + self.weight_sigma * self.weight_epsilon
            bias = self.bias_mu + self.bias_sigma * self.bias_epsilon
            return F.linear(x, weight, bias)
        return F.linear(x, self.weight_mu, self.bias_mu)


class DuelingC51Head(nn.Module):
    """Value and advantage streams (noisy two-layer MLPs) combined per atom: v + a - mean(a)."""

    def __init__(self, in_dim: int, num_actions: int, atoms: int, hidden_dim: int = 256,
                 noisy_std: float = 0.1) -> None:
        super().__init__()
        self.num_actions = num_actions
        self.atoms = atoms
        self.fc_h_v = NoisyLinear(in_dim, hidden_dim, noisy_std)
        self.fc_z_v = NoisyLinear(hidden_dim, atoms, noisy_std)
        self.fc_h_a = NoisyLinear(in_dim, hidden_dim, noisy_std)
        self.fc_z_a = NoisyLinear(hidden_dim, num_actions * atoms, noisy_std)

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        """Per-action atom logits, shape (B, A, atoms)."""
        v = self.fc_z_v(F.relu(self.fc_h_v(h))).view(-1, 1, self.atoms)
        a = self.fc_z_a(F.relu(self.fc_h_a(h))).view(-1, self.num_actions, self.atoms)
        return v + a - a.mean(1, keepdim=True)


class RainbowNetwork(nn.Module):
    """Encoder + dueling C51 head. ``forward`` gives probabilities (or log-probabilities) over the support."""

    def __init__(self, obs_shape: tuple[int, int, int], num_actions: int, atoms: int = 51, hidden_dim: int = 256,
                 noisy_std: float = 0.1) -> None:
        super().__init__()
        self.encoder = DataEfficientEncoder(obs_shape)
        self.head = DuelingC51Head(self.encoder.repr_dim, num_actions, atoms, hidden_dim, noisy_std)

    def forward(self, obs: torch.Tensor, log: bool = False) -> torch.Tensor:
        logits = self.head(self.encoder(obs))
        return F.log_softmax(logits, dim=2) if log else F.softmax(logits, dim=2)

    def noisy_layers(self) -> list[NoisyLinear]:
        return [m for m in self.modules() if isinstance(m, NoisyLinear)]

    def reset_noise(self, generator: torch.Generator | None = None) -> None:
        for layer in self.noisy_layers():
            layer.reset_noise(generator)
