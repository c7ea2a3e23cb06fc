"""The one interface every self-supervised loss implements.

A loss is an ``nn.Module`` built from a :class:`LossSpec` (encoder and action dimensions, what the setting
provides) and its own hyperparameters. ``forward(ctx)`` returns a dict: entries named ``loss`` are weighted
and summed by the combination, the rest are diagnostics. Momentum copies belong to the loss;
``momentum_pairs`` names them with their EMA rate and ``update_momentum`` moves them (the agent calls it
right after the SAC target update, as Algorithm 1 orders).
"""

from __future__ import annotations

import abc
import copy
from collections.abc import Callable
from dataclasses import dataclass, field

import torch
from torch import nn


@dataclass(frozen=True)
class LossSpec:
    repr_dim: int
    action_dim: int
    discrete_actions: bool = False
    obs_shape: tuple[int, int, int] = (9, 84, 84)
    num_frames: int = 3
    provides: frozenset[str] = frozenset({"action", "reward", "next_obs", "actor", "critic"})
    """What the setting can give a loss: action, reward, next_obs, actor, critic."""
    encoder_tau: float = 0.05
    critic_tau: float = 0.01


@dataclass
class SSLContext:
    """Everything a loss may read for one batch. Latents are computed once and shared between losses."""

    views: dict[str, Callable[[], torch.Tensor]]
    """Lazy uint8 image views: obs_rl, next_obs_rl, obs_ssl, next_obs_ssl."""
    encoder: nn.Module
    momentum_encoder: nn.Module | None
    action: torch.Tensor | None = None
    reward: torch.Tensor | None = None
    not_done: torch.Tensor | None = None
    actor: nn.Module | None = None
    critic: nn.Module | None = None
    critic_target: nn.Module | None = None
    _images: dict[str, torch.Tensor] = field(default_factory=dict)
    _latents: dict[tuple[str, str], torch.Tensor] = field(default_factory=dict)

    def image(self, view: str) -> torch.Tensor:
        if view not in self._images:
            if view not in self.views:
                raise KeyError(f"unknown view {view!r}; available: {sorted(self.views)}")
            self._images[view] = self.views[view]()
        return self._images[view]

    def z(self, view: str) -> torch.Tensor:
        """Online encoder with gradients."""
        key = ("online", view)
        if key not in self._latents:
            self._latents[key] = self.encoder(self.image(view))
        return self._latents[key]

    def z_stopgrad(self, view: str) -> torch.Tensor:
        """Online encoder without gradients (future-feature targets, as the authors' code does)."""
        key = ("online_sg", view)
        if key not in self._latents:
            with torch.no_grad():
                self._latents[key] = self.encoder(self.image(view))
        return self._latents[key]

    def z_momentum(self, view: str) -> torch.Tensor:
        """Momentum (target) encoder, no gradients."""
        if self.momentum_encoder is None:
            raise RuntimeError("this setting has no momentum encoder")
        key = ("momentum", view)
        if key not in self._latents:
            with torch.no_grad():
                self._latents[key] = self.momentum_encoder(self.image(view))
        return self._latents[key]


def two_layer_mlp(in_dim: int, hidden_dim: int, out_dim: int) -> nn.Sequential:
    """The paper's SSL heads: Linear, ReLU, Linear."""
    return nn.Sequential(nn.Linear(in_dim, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, out_dim))


class SSLLoss(nn.Module, abc.ABC):
    """Base class. Subclasses set ``name`` and ``requires`` and implement ``forward``."""

    name: str = ""
    requires: frozenset[str] = frozenset()
    summary: str = ""

    def __init__(self, spec: LossSpec) -> None:
        super().__init__()
        missing = sorted(self.requires - spec.provides)
        if missing:
            raise ValueError(f"SSL loss {self.name!r} needs {', '.join(missing)}, which this setting does not "
                             f"provide (it provides {sorted(spec.provides)})")
        self.spec = spec

    @abc.abstractmethod
    def forward(self, ctx: SSLContext) -> dict[str, torch.Tensor]:
        """Return ``{"loss": scalar, ...diagnostics}`` for one batch."""

    def momentum_pairs(self) -> list[tuple[nn.Module, nn.Module, float]]:
        """(online, momentum copy, tau) triples owned by this loss."""
        return []

    def momentum_parameters(self) -> set[int]:
        return {id(p) for _, target, _ in self.momentum_pairs() for p in target.parameters()}

    def trainable_parameters(self) -> list[nn.Parameter]:
        skip = self.momentum_parameters()
        return [p for p in self.parameters() if id(p) not in skip]

    @torch.no_grad()
    def update_momentum(self) -> None:
        for online, target, tau in self.momentum_pairs():
            soft_update(online, target, tau)


def momentum_copy(module: nn.Module) -> nn.Module:
    """A frozen deep copy, to be moved by EMA only."""
    target = copy.deepcopy(module)
    for p in target.parameters():
        p.requires_grad_(False)
    return target


@torch.no_grad()
def soft_update(online: nn.Module, target: nn.Module, tau: float) -> None:
    """theta' <- tau * theta + (1 - tau) * theta'."""
    for p, tp in zip(online.parameters(), target.parameters(), strict=True):
        tp.data.lerp_(p.data, tau)
