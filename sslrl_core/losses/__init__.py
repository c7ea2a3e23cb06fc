"""Self-supervised losses. ``LOSSES`` is the one name-to-class registry."""

from __future__ import annotations

from sslrl_core.losses.base import LossSpec, SSLContext, SSLLoss
from sslrl_core.losses.context import CONTEXT_LOSSES
from sslrl_core.losses.pairwise import BYOL, CURL, DINO, CURLWithAction, CURLWithCritic, SimSiam
from sslrl_core.losses.reconstruction import AutoEncoder, MaskedAutoEncoder
from sslrl_core.losses.transformation import RotationCLS, ShuffleCLS

LOSSES: dict[str, type[SSLLoss]] = {
    cls.name: cls
    for cls in (CURL, CURLWithAction, CURLWithCritic, BYOL, DINO, SimSiam, RotationCLS, ShuffleCLS,
                AutoEncoder, MaskedAutoEncoder, *CONTEXT_LOSSES.values())
}

__all__ = ["LOSSES", "LossSpec", "SSLContext", "SSLLoss"]
