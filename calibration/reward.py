"""The reacher reward of the paper: 1 when the tool is within a distance of the target, else -1e-3.

The paper does not state the threshold; 30 mm is our default: with the twin's 25 mm cube and the tip kept
5 mm above its top face, the tip is at least 17.5 mm from the cube centre, so 30 mm means "tip over the
cube" and leaves room for calibration error on the robot. It is a parameter everywhere.
"Within" is strict (distance < threshold), as the paper words it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SUCCESS_REWARD = 1.0
STEP_PENALTY = -1e-3
DEFAULT_THRESHOLD_MM = 30.0


@dataclass(frozen=True)
class RewardResult:
    reward: float
    distance_mm: float
    success: bool


@dataclass(frozen=True)
class ReachReward:
    """Sparse reach reward; distances in mm, robot frame."""

    threshold_mm: float = DEFAULT_THRESHOLD_MM
    success_reward: float = SUCCESS_REWARD
    failure_reward: float = STEP_PENALTY

    def __post_init__(self) -> None:
        if not (np.isfinite(self.threshold_mm) and self.threshold_mm > 0):
            raise ValueError(f"threshold_mm must be a positive number, got {self.threshold_mm}")

    def __call__(self, tool_mm: np.ndarray, target_mm: np.ndarray) -> RewardResult:
        tool = np.asarray(tool_mm, dtype=np.float64).reshape(-1)
        target = np.asarray(target_mm, dtype=np.float64).reshape(-1)
        if tool.shape != (3,) or target.shape != (3,):
            raise ValueError(
                f"tool and target must be 3-D points, got shapes {np.shape(tool_mm)} and "
                f"{np.shape(target_mm)}"
            )
        if not (np.all(np.isfinite(tool)) and np.all(np.isfinite(target))):
            raise ValueError(
                "tool and target positions must be finite; a lost target is not a position "
                "(re-detect it before computing a reward)"
            )
        distance = float(np.linalg.norm(tool - target))
        success = distance < self.threshold_mm
        return RewardResult(self.success_reward if success else self.failure_reward, distance, success)


def reach_reward(
    tool_mm: np.ndarray, target_mm: np.ndarray, threshold_mm: float = DEFAULT_THRESHOLD_MM
) -> RewardResult:
    """Functional form of ``ReachReward``."""
    return ReachReward(threshold_mm)(tool_mm, target_mm)
