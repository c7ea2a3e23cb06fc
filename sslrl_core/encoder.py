"""The pixel encoder of the paper and its ablation variants.

The encoder is split into a conv trunk and a head (fc, LayerNorm, optional tanh, optional extra layers)
because SAC's actor shares the critic's conv layers (the same Parameter objects) but owns its head.
"""

from __future__ import annotations

import torch
from torch import nn

from sslrl_core.config import EncoderConfig


def weight_init(module: nn.Module) -> None:
    """The authors' init: orthogonal Linear, delta-orthogonal conv (centre tap orthogonal, ReLU gain), zero bias."""
    if isinstance(module, nn.Linear):
        nn.init.orthogonal_(module.weight.data)
        if module.bias is not None:
            module.bias.data.fill_(0.0)
    elif isinstance(module, nn.Conv2d | nn.ConvTranspose2d):
        assert module.weight.size(2) == module.weight.size(3)
        module.weight.data.fill_(0.0)
        if module.bias is not None:
            module.bias.data.fill_(0.0)
        mid = module.weight.size(2) // 2
        nn.init.orthogonal_(module.weight.data[:, :, mid, mid], nn.init.calculate_gain("relu"))


def orthogonal_conv_init(module: nn.Module) -> None:
    """The official DrQ's init: orthogonal Linear; the whole conv kernel orthogonal with ReLU gain; zero bias."""
    if isinstance(module, nn.Conv2d | nn.ConvTranspose2d):
        nn.init.orthogonal_(module.weight.data, nn.init.calculate_gain("relu"))
        if module.bias is not None:
            module.bias.data.fill_(0.0)
    else:
        weight_init(module)


CONV_INITS = {"delta-orthogonal": weight_init, "orthogonal": orthogonal_conv_init}


class ResidualBlock(nn.Module):
    """Two 3x3 convs of the same width with an identity skip (padding keeps the spatial size)."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(channels, channels, 3, padding=1)
        self.conv2 = nn.Conv2d(channels, channels, 3, padding=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(x + self.conv2(torch.relu(self.conv1(x))))


class ConvTrunk(nn.Module):
    """Conv(C->F, 3, stride 2) then (num_layers - 1) x Conv(F->F, 3); pixels are scaled to [0, 1] here."""

    def __init__(self, obs_shape: tuple[int, int, int], cfg: EncoderConfig) -> None:
        super().__init__()
        channels, height, width = obs_shape
        nf = cfg.num_filters
        layers: list[nn.Module] = [nn.Conv2d(channels, nf, 3, stride=2), nn.ReLU()]
        plain = cfg.num_layers - 1 if cfg.arch == "conv" else cfg.num_layers - 3
        for _ in range(plain):
            layers += [nn.Conv2d(nf, nf, 3, stride=1), nn.ReLU()]
        if cfg.arch == "resnet":
            layers.append(ResidualBlock(nf))
        self.net = nn.Sequential(*layers)
        self.obs_shape = obs_shape
        with torch.no_grad():
            self.out_dim = int(self.net(torch.zeros(1, channels, height, width)).numel())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = obs.float() / 255.0 if obs.dtype == torch.uint8 else obs
        return self.net(x).flatten(1)


class EncoderHead(nn.Module):
    """fc -> LayerNorm -> (tanh) -> (extra Linear+ReLU layers)."""

    def __init__(self, in_dim: int, cfg: EncoderConfig) -> None:
        super().__init__()
        self.fc = nn.Linear(in_dim, cfg.feature_dim)
        self.ln = nn.LayerNorm(cfg.feature_dim)
        self.tanh = cfg.tanh
        extra: list[nn.Module] = []
        dim = cfg.feature_dim
        for _ in range(cfg.extra_layers):
            extra += [nn.Linear(dim, cfg.extra_dim), nn.ReLU()]
            dim = cfg.extra_dim
        self.extra = nn.Sequential(*extra)
        self.out_dim = dim

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        z = self.ln(self.fc(h))
        if self.tanh:
            z = torch.tanh(z)
        return self.extra(z)


class PixelEncoder(nn.Module):
    """Trunk + head. ``repr_dim`` is the representation size every head is built from."""

    def __init__(self, obs_shape: tuple[int, int, int], cfg: EncoderConfig, trunk: ConvTrunk | None = None) -> None:
        super().__init__()
        self.trunk = trunk if trunk is not None else ConvTrunk(obs_shape, cfg)
        self.head = EncoderHead(self.trunk.out_dim, cfg)
        self.repr_dim = self.head.out_dim
        self.head.apply(weight_init)
        if trunk is None:
            self.trunk.apply(CONV_INITS[cfg.conv_init])

    def forward(self, obs: torch.Tensor, detach_trunk: bool = False) -> torch.Tensor:
        h = self.trunk(obs)
        if detach_trunk:
            h = h.detach()
        return self.head(h)

    def head_parameters(self) -> list[nn.Parameter]:
        return list(self.head.parameters())
