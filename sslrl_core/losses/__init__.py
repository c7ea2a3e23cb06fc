"""Self-supervised losses. ``LOSSES`` is the one name-to-class registry."""

from __future__ import annotations

from sslrl_core.losses.base import LossSpec, SSLContext, SSLLoss

LOSSES: dict[str, type[SSLLoss]] = {}

__all__ = ["LOSSES", "LossSpec", "SSLContext", "SSLLoss"]
