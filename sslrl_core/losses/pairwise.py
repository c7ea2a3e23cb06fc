"""Pairwise losses: CURL (+ action / critic variants), BYOL, DINO, SimSiam (paper, appendix A.1 and A.3.2).

Views follow Algorithm 1: the online branch sees the RL view ``obs_rl`` (s_a), the other branch the SSL view
``obs_ssl`` (s_p). Projectors and predictors are two-layer MLPs, hidden 256, output 128; momentum projectors
move by EMA at the encoder's rate.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from sslrl_core.losses.base import LossSpec, SSLContext, SSLLoss, momentum_copy, two_layer_mlp


class CURL(SSLLoss):
    """InfoNCE with a bilinear similarity q^T W k; keys from the momentum encoder; no temperature (CURL)."""

    name = "curl"
    summary = "contrastive: bilinear InfoNCE, momentum key encoder"

    def __init__(self, spec: LossSpec, extra_dim: int = 0) -> None:
        super().__init__(spec)
        dim = spec.repr_dim + extra_dim
        self.W = nn.Parameter(torch.rand(dim, dim))  # uniform [0, 1) as in CURL

    def queries(self, ctx: SSLContext) -> torch.Tensor:
        return ctx.z("obs_rl")

    def keys(self, ctx: SSLContext) -> torch.Tensor:
        return ctx.z_momentum("obs_ssl")

    def forward(self, ctx: SSLContext) -> dict[str, torch.Tensor]:
        q, k = self.queries(ctx), self.keys(ctx).detach()
        logits = q @ self.W @ k.T
        logits = logits - logits.max(dim=1, keepdim=True).values.detach()  # numerical stability only
        labels = torch.arange(q.shape[0], device=q.device)
        loss = F.cross_entropy(logits, labels)
        accuracy = (logits.argmax(1) == labels).float().mean()
        return {"loss": loss, "accuracy": accuracy.detach()}


class CURLWithAction(CURL):
    """CURL on [representation, actor output]: the actor's deterministic action of each view."""

    name = "curl-w-action"
    requires = frozenset({"actor"})
    summary = "CURL on [z, actor(s)]"

    def __init__(self, spec: LossSpec) -> None:
        super().__init__(spec, extra_dim=spec.action_dim)

    def queries(self, ctx: SSLContext) -> torch.Tensor:
        image = ctx.image("obs_rl")
        action, _, _ = ctx.actor.from_trunk(ctx.encoder.trunk(image), deterministic=True)
        return torch.cat([ctx.z("obs_rl"), action], dim=1)

    def keys(self, ctx: SSLContext) -> torch.Tensor:
        with torch.no_grad():
            action, _, _ = ctx.actor(ctx.image("obs_ssl"), deterministic=True)
        return torch.cat([ctx.z_momentum("obs_ssl"), action], dim=1)


class CURLWithCritic(CURL):
    """CURL on [representation, Q1, Q2] of the batch's action; keys from the target critic."""

    name = "curl-w-critic"
    requires = frozenset({"critic", "action"})
    summary = "CURL on [z, Q1(s, a), Q2(s, a)]"

    def __init__(self, spec: LossSpec) -> None:
        super().__init__(spec, extra_dim=2)

    def queries(self, ctx: SSLContext) -> torch.Tensor:
        z = ctx.z("obs_rl")
        q1, q2 = ctx.critic.from_features(z, ctx.action)
        return torch.cat([z, q1, q2], dim=1)

    def keys(self, ctx: SSLContext) -> torch.Tensor:
        z = ctx.z_momentum("obs_ssl")
        with torch.no_grad():
            q1, q2 = ctx.critic_target.from_features(z, ctx.action)
        return torch.cat([z, q1, q2], dim=1)


def _normalised_mse(p: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """||p/|p| - z/|z|||^2 = 2 - 2 cos(p, z), per sample."""
    return 2.0 - 2.0 * F.cosine_similarity(p, z, dim=-1)


class BYOL(SSLLoss):
    """Online projector + predictor regress the momentum projector of the other view; symmetric."""

    name = "byol"
    summary = "BYOL: predictor regresses the momentum projection, symmetric"

    def __init__(self, spec: LossSpec, hidden_dim: int = 256, out_dim: int = 128) -> None:
        super().__init__(spec)
        self.projector = two_layer_mlp(spec.repr_dim, hidden_dim, out_dim)
        self.predictor = two_layer_mlp(out_dim, hidden_dim, out_dim)
        self.projector_momentum = momentum_copy(self.projector)

    def momentum_pairs(self):
        return [(self.projector, self.projector_momentum, self.spec.encoder_tau)]

    def forward(self, ctx: SSLContext) -> dict[str, torch.Tensor]:
        p1 = self.predictor(self.projector(ctx.z("obs_rl")))
        p2 = self.predictor(self.projector(ctx.z("obs_ssl")))
        with torch.no_grad():
            t1 = self.projector_momentum(ctx.z_momentum("obs_rl"))
            t2 = self.projector_momentum(ctx.z_momentum("obs_ssl"))
        loss = 0.5 * (_normalised_mse(p1, t2) + _normalised_mse(p2, t1)).mean()
        return {"loss": loss}


class DINO(SSLLoss):
    """Self-distillation: student softmax (temp 0.1) matches the centred teacher softmax (temp 0.04)."""

    name = "dino"
    summary = "DINO: centred momentum teacher, cross-entropy"

    def __init__(self, spec: LossSpec, hidden_dim: int = 256, out_dim: int = 128, student_temp: float = 0.1,
                 teacher_temp: float = 0.04, center_momentum: float = 0.9) -> None:
        super().__init__(spec)
        self.projector = two_layer_mlp(spec.repr_dim, hidden_dim, out_dim)
        self.projector_momentum = momentum_copy(self.projector)
        self.register_buffer("center", torch.zeros(1, out_dim))
        self.student_temp = student_temp
        self.teacher_temp = teacher_temp
        self.center_momentum = center_momentum

    def momentum_pairs(self):
        return [(self.projector, self.projector_momentum, self.spec.encoder_tau)]

    def forward(self, ctx: SSLContext) -> dict[str, torch.Tensor]:
        student = self.projector(torch.cat([ctx.z("obs_rl"), ctx.z("obs_ssl")]))
        with torch.no_grad():
            # Views swapped: the student's view 1 is matched to the teacher's view 2 and vice versa.
            teacher = self.projector_momentum(torch.cat([ctx.z_momentum("obs_ssl"), ctx.z_momentum("obs_rl")]))
            targets = F.softmax((teacher - self.center) / self.teacher_temp, dim=-1)
        loss = torch.sum(-targets * F.log_softmax(student / self.student_temp, dim=-1), dim=-1).mean()
        with torch.no_grad():
            self.center.mul_(self.center_momentum).add_((1 - self.center_momentum) * teacher.mean(0, keepdim=True))
        return {"loss": loss}


class SimSiam(SSLLoss):
    """One online branch: predictor output vs stop-gradient projection of the other view; symmetric."""

    name = "simsiam"
    summary = "SimSiam: negative cosine, stop-gradient, no momentum"

    def __init__(self, spec: LossSpec, hidden_dim: int = 256, out_dim: int = 128) -> None:
        super().__init__(spec)
        self.projector = two_layer_mlp(spec.repr_dim, hidden_dim, out_dim)
        self.predictor = two_layer_mlp(out_dim, hidden_dim, out_dim)

    def forward(self, ctx: SSLContext) -> dict[str, torch.Tensor]:
        g1, g2 = self.projector(ctx.z("obs_rl")), self.projector(ctx.z("obs_ssl"))
        h1, h2 = self.predictor(g1), self.predictor(g2)
        loss = -0.5 * (F.cosine_similarity(h1, g2.detach(), dim=-1) + F.cosine_similarity(h2, g1.detach(), dim=-1))
        return {"loss": loss.mean()}
