"""Hooks that see every training transition (bag recording, live monitors) without touching the loop."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np


class TransitionObserver(Protocol):
    def on_reset(self, obs: np.ndarray, info: dict[str, Any]) -> None: ...

    def on_step(self, action: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool, truncated: bool,
                info: dict[str, Any]) -> None: ...

    def close(self) -> None: ...
