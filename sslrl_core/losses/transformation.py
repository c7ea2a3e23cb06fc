"""Transformation awareness: RotationCLS and ShuffleCLS (two-layer MLP classifiers, hidden 1024)."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from sslrl_core.losses.base import LossSpec, SSLContext, SSLLoss, two_layer_mlp


class RotationCLS(SSLLoss):
    """Classify the rotation (0, 90, 180, 270 degrees) applied to the augmented frame stack."""

    name = "rotation-cls"
    summary = "classify 0/90/180/270 degree rotations of the augmented stack"

    def __init__(self, spec: LossSpec, hidden_dim: int = 1024) -> None:
        super().__init__(spec)
        self.classifier = two_layer_mlp(spec.repr_dim, hidden_dim, 4)

    def forward(self, ctx: SSLContext) -> dict[str, torch.Tensor]:
        image = ctx.image("obs_rl")
        rotated = torch.cat([torch.rot90(image, k, dims=(-2, -1)) for k in (1, 2, 3)])
        z = torch.cat([ctx.z("obs_rl"), ctx.encoder(rotated)])
        batch = image.shape[0]
        labels = torch.arange(4, device=z.device).repeat_interleave(batch)
        logits = self.classifier(z)
        return {"loss": F.cross_entropy(logits, labels),
                "accuracy": (logits.argmax(1) == labels).float().mean().detach()}


class ShuffleCLS(SSLLoss):
    """Shuffle Tuple for RL: was (s, s') swapped? The classifier also sees the action (binary logit)."""

    name = "shuffle-cls"
    requires = frozenset({"action", "next_obs"})
    summary = "classify whether (s, s') was swapped, given the action"

    def __init__(self, spec: LossSpec, hidden_dim: int = 1024) -> None:
        super().__init__(spec)
        action_dim = spec.action_dim
        self.classifier = two_layer_mlp(2 * spec.repr_dim + action_dim, hidden_dim, 1)

    def forward(self, ctx: SSLContext) -> dict[str, torch.Tensor]:
        z, z_next = ctx.z("obs_rl"), ctx.z("next_obs_rl")
        swapped = torch.rand(z.shape[0], 1, device=z.device) < 0.5
        first = torch.where(swapped, z_next, z)
        second = torch.where(swapped, z, z_next)
        action = _action_input(ctx.action, self.spec)
        logits = self.classifier(torch.cat([first, second, action], dim=1))
        target = swapped.float()
        return {"loss": F.binary_cross_entropy_with_logits(logits, target),
                "accuracy": ((logits > 0).float() == target).float().mean().detach()}


def _action_input(action: torch.Tensor, spec: LossSpec) -> torch.Tensor:
    """Continuous actions as they are; discrete action indices as one-hot vectors."""
    if spec.discrete_actions:
        return F.one_hot(action.long().view(-1), spec.action_dim).float()
    return action
