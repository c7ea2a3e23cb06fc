"""Multi-step returns: the window of n transitions after t, cut at the first episode end."""

from __future__ import annotations

import numpy as np
import torch


def window_steps(ended: np.ndarray) -> np.ndarray:
    """(B, n) episode-end flags of transitions t..t+n-1 -> steps m in 1..n, up to and including the first end."""
    ended = np.asarray(ended, dtype=bool)
    n = ended.shape[1]
    return np.where(ended.any(axis=1), ended.argmax(axis=1) + 1, n).astype(np.int64)


def window_mask(steps: np.ndarray, n: int) -> np.ndarray:
    """(B, n) mask of the transitions that count in each window: k < m."""
    return np.arange(n)[None, :] < np.asarray(steps)[:, None]


def discounted_return(rewards: torch.Tensor, discount: float) -> torch.Tensor:
    """sum_k discount^k r_{t+k} over a (B, n) window whose entries past the episode end are zero."""
    powers = discount ** torch.arange(rewards.shape[1], dtype=rewards.dtype, device=rewards.device)
    return rewards @ powers


def bootstrap_discount(steps: torch.Tensor, terminal: torch.Tensor, discount: float) -> torch.Tensor:
    """gamma^m for the value of s_{t+m}, and 0 when the window ended in a true termination."""
    return (discount ** steps.to(terminal.dtype)) * (1.0 - terminal)
