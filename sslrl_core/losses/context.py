"""RL context prediction (paper, Table "I/O of RL context prediction losses").

Input: the representation of s and one more quantity h (s', a or r); output: the remaining ones, with a
two-layer MLP (hidden 1024). Two-output losses share the head except the last, task-specific layer.
Continuous targets use MSE, discrete actions cross-entropy. The future target is the online encoder's
representation of s' without gradient, as in the authors' code.

"Plain" two-output losses average the error per output element (so the 50-d feature target outweighs a
scalar reward); "Balanced" ones average each target's loss separately, then average the two.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from sslrl_core.losses.base import LossSpec, SSLContext, SSLLoss

# name: (given quantity, targets)
CONTEXT_TASKS: dict[str, tuple[str, tuple[str, ...]]] = {
    "extract-a": ("future", ("action",)),
    "extract-r": ("future", ("reward",)),
    "guess-a": ("reward", ("action",)),
    "guess-f": ("reward", ("future",)),
    "predict-f": ("action", ("future",)),
    "predict-r": ("action", ("reward",)),
    "extract-ar": ("future", ("action", "reward")),
    "guess-af": ("reward", ("action", "future")),
    "predict-fr": ("action", ("future", "reward")),
}

_NEEDS = {"future": "next_obs", "action": "action", "reward": "reward"}


class ContextPrediction(SSLLoss):
    """Base of the nine context losses; subclasses set ``name``, ``given``, ``targets``, ``balanced``."""

    given: str = ""
    targets: tuple[str, ...] = ()
    balanced: bool = False

    def __init__(self, spec: LossSpec, hidden_dim: int = 1024, embed_dim: int = 1024) -> None:
        super().__init__(spec)
        given_dim = spec.repr_dim if self.given == "future" else self._raw_dim(self.given)
        # s' enters as its representation; an action or a reward through a learned embedding layer.
        self.embed = None if self.given == "future" else nn.Sequential(nn.Linear(given_dim, embed_dim), nn.ReLU())
        in_dim = spec.repr_dim + (spec.repr_dim if self.given == "future" else embed_dim)
        self.shared = nn.Sequential(nn.Linear(in_dim, hidden_dim), nn.ReLU())
        self.out = nn.ModuleDict({t: nn.Linear(hidden_dim, self._out_dim(t)) for t in self.targets})

    def _raw_dim(self, quantity: str) -> int:
        return self.spec.action_dim if quantity == "action" else 1

    def _out_dim(self, target: str) -> int:
        if target == "future":
            return self.spec.repr_dim
        return self.spec.action_dim if target == "action" else 1

    def _quantity(self, ctx: SSLContext, quantity: str) -> torch.Tensor:
        if quantity == "future":
            return ctx.z_stopgrad("next_obs_rl")
        if quantity == "reward":
            return ctx.reward
        if self.spec.discrete_actions:
            return ctx.action.long().view(-1)
        return ctx.action

    def _given_input(self, ctx: SSLContext) -> torch.Tensor:
        value = self._quantity(ctx, self.given)
        if self.given == "future":
            return value
        if self.given == "action" and self.spec.discrete_actions:
            value = F.one_hot(value, self.spec.action_dim).float()
        return self.embed(value)

    def target_losses(self, ctx: SSLContext) -> dict[str, tuple[torch.Tensor, int]]:
        """Per target: (mean loss over its elements, number of elements per sample)."""
        h = self.shared(torch.cat([ctx.z("obs_rl"), self._given_input(ctx)], dim=1))
        out = {}
        for target in self.targets:
            pred = self.out[target](h)
            truth = self._quantity(ctx, target)
            if target == "action" and self.spec.discrete_actions:
                out[target] = (F.cross_entropy(pred, truth), 1)
            else:
                out[target] = (F.mse_loss(pred, truth), pred.shape[1])
        return out

    def forward(self, ctx: SSLContext) -> dict[str, torch.Tensor]:
        per_target = self.target_losses(ctx)
        if self.balanced:
            loss = sum(value for value, _ in per_target.values()) / len(per_target)
        else:
            total = sum(n for _, n in per_target.values())
            loss = sum(value * n for value, n in per_target.values()) / total
        metrics = {f"{name}_loss": value.detach() for name, (value, _) in per_target.items()}
        return {"loss": loss, **metrics}


def _make(name: str, balanced: bool) -> type[ContextPrediction]:
    given, targets = CONTEXT_TASKS[name]
    full = f"{name}-balanced" if balanced else name
    requires = frozenset(_NEEDS[q] for q in (given, *targets))
    pretty = " + ".join(targets)
    summary = f"predict {pretty} from (s, {given})" + (", each target averaged separately" if balanced else "")
    cls_name = "".join(part.capitalize() for part in full.split("-"))
    return type(cls_name, (ContextPrediction,), {"name": full, "given": given, "targets": targets,
                                                 "balanced": balanced, "requires": requires, "summary": summary,
                                                 "__module__": __name__})


CONTEXT_LOSSES: dict[str, type[ContextPrediction]] = {}
for _name, (_given, _targets) in CONTEXT_TASKS.items():
    CONTEXT_LOSSES[_name] = _make(_name, balanced=False)
    if len(_targets) == 2:
        CONTEXT_LOSSES[f"{_name}-balanced"] = _make(_name, balanced=True)
