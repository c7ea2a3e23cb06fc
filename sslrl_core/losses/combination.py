"""A weighted sum of any number of SSL losses (the paper's L_Combo), one optimiser step per update."""

from __future__ import annotations

import torch
from torch import nn

from sslrl_core.config import SSLLossConfig
from sslrl_core.losses.base import LossSpec, SSLContext, SSLLoss

LOG10_OFF = -4.0


def effective_weight(weight: float, scale: str) -> float:
    """linear: the weight itself (>= 0); log10: 10**x, with x <= -4 meaning off (the ELo search's rule)."""
    if scale == "linear":
        if weight < 0:
            raise ValueError(f"linear SSL weights must be >= 0, got {weight}")
        return float(weight)
    if scale == "log10":
        return 0.0 if weight <= LOG10_OFF else float(10.0 ** weight)
    raise ValueError(f"unknown SSL weight scale {scale!r}; use linear or log10")


class SSLCombination(nn.Module):
    """Builds only the losses with a non-zero weight, so a zero weight costs nothing and changes nothing."""

    def __init__(self, configs: list[SSLLossConfig], scale: str, spec: LossSpec,
                 registry: dict[str, type[SSLLoss]]) -> None:
        super().__init__()
        losses, weights, names = [], [], []
        seen: set[str] = set()
        for cfg in configs:
            if cfg.name not in registry:
                raise ValueError(f"unknown SSL loss {cfg.name!r}; known losses: {', '.join(sorted(registry))}")
            if cfg.name in seen:
                raise ValueError(f"SSL loss {cfg.name!r} listed twice; give it one weight")
            seen.add(cfg.name)
            weight = effective_weight(cfg.weight, scale)
            if weight == 0.0:
                continue
            try:
                losses.append(registry[cfg.name](spec, **cfg.params))
            except TypeError as exc:
                raise ValueError(f"SSL loss {cfg.name!r}: bad parameters {cfg.params}: {exc}") from exc
            weights.append(weight)
            names.append(cfg.name)
        self.losses = nn.ModuleList(losses)
        self.weights = weights
        self.names = names

    def __len__(self) -> int:
        return len(self.losses)

    def forward(self, ctx: SSLContext) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """The weighted total and the metrics as detached 0-dim tensors (read when logged: sslrl_core.metrics)."""
        total = None
        metrics: dict[str, torch.Tensor] = {}
        for name, weight, loss in zip(self.names, self.weights, self.losses, strict=True):
            out = loss(ctx)
            value = out["loss"]
            total = weight * value if total is None else total + weight * value
            for key, item in out.items():
                metrics[f"ssl/{name}/{key}"] = item.detach()
        if total is None:
            raise RuntimeError("no active SSL loss: check len(combination) before calling it")
        metrics["ssl/total_loss"] = total.detach()
        return total, metrics

    def trainable_parameters(self) -> list[nn.Parameter]:
        return [p for loss in self.losses for p in loss.trainable_parameters()]

    def update_momentum(self) -> None:
        for loss in self.losses:
            loss.update_momentum()
